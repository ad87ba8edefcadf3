// Objects without masks: weight-free proposals place K objects on ordinary photos.
#include "flowanything/scene/object_proposals.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "flowanything/dataset/manifest.h"
#include "flowanything/depth/scene_depth.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/models/network_models.h"
#include "flowanything/scene/segments.h"
#include "flowanything/testing/test_data.h"

namespace fa {
namespace {

TEST(ObjectProposals, TwoObjectsWithoutMasksOnAtLeastSevenOfTheEightSharedPhotos) {
  FA_REQUIRE_SHARED_DATA(data);
  const NetworkDepth model(std::shared_ptr<const InferenceEngine>(LoadEngine(data + "/models/tcmonodepth_tcsmallnet_192x320.onnx", 2)),
                           FindDepthPreset("tcmonodepth"));
  int photos = 0, with_two = 0;
  for (const auto& e : std::filesystem::directory_iterator(data + "/photos")) {
    const std::string path = e.path().string();
    if (!(path.ends_with(".png") || path.ends_with(".jpg"))) continue;
    const cv::Mat3b photo = ReadPhoto(path);
    const SceneDepth depth = model.Estimate(photo, path);
    ObjectProposalOptions o;
    o.wanted = 2;
    const cv::Mat1i instances = ProposeObjects(photo, depth.disparity, depth.p_min, depth.p_max, o);
    ObjectPick pick;
    pick.max_objects = 2;
    const Segmentation s = PickObjects(instances, pick, 0);
    std::cout << "[ figure ] " << e.path().filename().string() << ": " << s.count() << " objects placed\n";
    ++photos;
    with_two += s.count() == 2;
    for (const ObjectInfo& obj : s.objects) {
      EXPECT_GE(obj.area, 0.005 * photo.total()) << path;
      EXPECT_LE(obj.area, 0.35 * photo.total()) << path;
    }
  }
  ASSERT_EQ(photos, 8);
  EXPECT_GE(with_two, 7);
}

TEST(ObjectProposals, ARunPlacingFewerThanAskedSaysSoAndRecordsBothNumbers) {
  // A flat grey photo of one depth: nothing can be an object.
  const std::string dir = testing::MakeTempDir("proposals");
  WritePng(dir + "/flat.png", cv::Mat3b(60, 80, cv::Vec3b(128, 128, 128)));
  WritePfm(dir + "/flat.pfm", cv::Mat1f(60, 80, 3.f));
  std::string err;
  const int rc = testing::RunCliBinary("generate --image " + dir + "/flat.png --depth " + dir +
                                           "/flat.pfm --depth-kind depth --objects 2 --out " + dir + "/out",
                                       &err);
  ASSERT_EQ(rc, 0) << err;
  EXPECT_NE(err.find("fewer moving objects than --objects 2"), std::string::npos) << err;
  const std::vector<nlohmann::json> lines = ReadManifestFile(dir + "/out/manifest.jsonl");
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0]["objects_requested"], 2);
  EXPECT_EQ(lines[0]["objects_placed"], 0);
}

}  // namespace
}  // namespace fa
