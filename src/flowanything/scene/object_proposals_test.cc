// Objects without masks: weight-free proposals place K objects on ordinary photos.
#include "flowanything/scene/object_proposals.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <opencv2/imgproc.hpp>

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

double IoU(const cv::Mat1b& a, const cv::Mat1b& b) {
  const double u = cv::countNonZero(a | b);
  return u > 0 ? cv::countNonZero(a & b) / u : 0;
}

int Count(const cv::Mat1i& instances) {
  double lo, hi;
  cv::minMaxLoc(instances, &lo, &hi);
  return static_cast<int>(hi);
}

// A 160x120 scene: a far, two-tone textured background (disparity 1, range 1..2) and a disc of
// radius 36 in front of it, striped in two pinks, with a yellow centre of radius 14.
struct DiscScene {
  cv::Mat3b image = cv::Mat3b(120, 160, cv::Vec3b(0, 0, 0));
  cv::Mat1f disparity = cv::Mat1f(120, 160, 1.f);
  cv::Mat1b disc = cv::Mat1b(120, 160, uchar(0)), centre = cv::Mat1b(120, 160, uchar(0));
  DiscScene() {
    cv::circle(disc, {80, 60}, 36, 255, cv::FILLED);
    cv::circle(centre, {80, 60}, 14, 255, cv::FILLED);
    for (int y = 0; y < image.rows; ++y)
      for (int x = 0; x < image.cols; ++x) {
        if (centre(y, x)) {
          image(y, x) = cv::Vec3b(30, 150, 210);
        } else if (disc(y, x)) {
          const double a = std::atan2(y - 60.0, x - 80.0);
          image(y, x) = static_cast<int>(std::floor(a * 12 / CV_PI)) % 2 ? cv::Vec3b(190, 70, 230) : cv::Vec3b(140, 40, 170);
        } else {
          image(y, x) = ((x / 10 + y / 10) % 2) ? cv::Vec3b(60, 120, 70) : cv::Vec3b(90, 150, 100);
        }
      }
  }
};

TEST(ObjectProposals, AnObjectOfContinuousDepthWithATexturedInteriorIsOneProposal) {
  // The disc's disparity is one smooth ramp, 1.2 at its top to 1.7 at its bottom: its centre and
  // stripes differ only in colour. Only a band along its border stands out strictly from depth.
  DiscScene scene;
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 160; ++x)
      if (scene.disc(y, x)) scene.disparity(y, x) = static_cast<float>(1.2 + 0.5 * (y - 24) / 72.0);
  ObjectProposalOptions o;
  o.wanted = 2;
  const cv::Mat1i instances = ProposeObjects(scene.image, scene.disparity, 1.0, 2.0, o);
  EXPECT_EQ(Count(instances), 1) << "one object of continuous depth proposed as several";
  EXPECT_GT(IoU(instances == 1, scene.disc), 0.9);
  // The border as snapped, grown by border_grow (1 px): the object takes the mixed pixels of its edge.
  ObjectProposalOptions tight = o;
  tight.border_grow = 0;
  const cv::Mat1b snapped = ProposeObjects(scene.image, scene.disparity, 1.0, 2.0, tight) == 1;
  cv::Mat1b grown;
  cv::dilate(snapped, grown, cv::getStructuringElement(cv::MORPH_ELLIPSE, {3, 3}));
  EXPECT_EQ(cv::countNonZero(grown != (instances == 1)), 0);
  EXPECT_GT(cv::countNonZero(grown), cv::countNonZero(snapped));
  EXPECT_GT(IoU(snapped, scene.disc), 0.9);
}

TEST(ObjectProposals, ACentreNearerByALargeDepthStepMayBeItsOwnObject) {
  // The disc is a little in front of the background (1.15), its centre far in front (1.9).
  DiscScene scene;
  scene.disparity.setTo(1.15f, scene.disc);
  scene.disparity.setTo(1.9f, scene.centre);
  ObjectProposalOptions o;
  o.wanted = 2;
  const cv::Mat1i instances = ProposeObjects(scene.image, scene.disparity, 1.0, 2.0, o);
  ASSERT_EQ(Count(instances), 2);
  const cv::Mat1b ring = scene.disc & ~scene.centre;
  const cv::Mat1b a = instances == 1, b = instances == 2;
  EXPECT_GT(std::max(IoU(a, ring), IoU(b, ring)), 0.85);
  EXPECT_GT(std::max(IoU(a, scene.centre), IoU(b, scene.centre)), 0.85);
}

TEST(ObjectProposals, NoPieceOfARegionTooLargeToBeAnObjectIsProposed) {
  // A 200x120 scene: a box of one continuous depth (disparity 1.8) filling the left 54 % of the
  // image to the frame (as the cat fills chelsea.png), in four colour stripes, beside a small disc
  // (1.6) on a far background (1.0). The box is larger than max_area (35 %), so its stripes merge
  // only up to the cap: a piece of it stands in front of the far background on part of its border
  // and runs on in depth into the rest of the box on the other.
  cv::Mat3b image(120, 200, cv::Vec3b(70, 130, 80));
  cv::Mat1f disparity(120, 200, 1.f);
  cv::Mat1b box(120, 200, uchar(0)), disc(120, 200, uchar(0));
  box(cv::Rect(0, 0, 108, 120)).setTo(255);
  cv::circle(disc, {164, 60}, 14, 255, cv::FILLED);
  static const cv::Vec3b stripes[] = {{40, 40, 200}, {200, 60, 40}, {40, 200, 200}, {200, 200, 60}};
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 200; ++x) {
      if (box(y, x)) {
        image(y, x) = stripes[x / 27];
        disparity(y, x) = 1.8f;
      } else if (disc(y, x)) {
        image(y, x) = cv::Vec3b(220, 120, 230);
        disparity(y, x) = 1.6f;
      }
    }
  ObjectProposalOptions o;
  o.wanted = 2;
  const cv::Mat1i instances = ProposeObjects(image, disparity, 1.0, 2.0, o);
  EXPECT_EQ(cv::countNonZero((instances > 0) & box), 0) << "a piece of the box proposed as an object";
  ASSERT_EQ(Count(instances), 1);
  EXPECT_GT(IoU(instances == 1, disc), 0.85);
  // Without the rule on the border the box's pieces are taken (what the rule is for).
  ObjectProposalOptions any = o;
  any.max_run_on_edge_share = -1;
  EXPECT_GT(cv::countNonZero((ProposeObjects(image, disparity, 1.0, 2.0, any) > 0) & box), 0.05 * cv::countNonZero(box));
}

// With FA_PROPOSALS_DEBUG_DIR set, the shared-photo test writes each photo's proposals there
// (and its disparity as grey, p_min black to p_max white, and the instance ids as 16-bit PNG).
void WriteOverlay(const std::string& name, const cv::Mat3b& photo, const cv::Mat1i& instances, const SceneDepth& depth) {
  const char* dir = std::getenv("FA_PROPOSALS_DEBUG_DIR");
  if (!dir) return;
  std::filesystem::create_directories(dir);
  const std::string stem = std::string(dir) + "/" + name;
  cv::Mat1b grey;
  depth.disparity.convertTo(grey, CV_8U, 255 / (depth.p_max - depth.p_min), -255 * depth.p_min / (depth.p_max - depth.p_min));
  WritePng(stem + "-disparity.png", grey);
  cv::Mat1w ids;
  instances.convertTo(ids, CV_16U);
  WritePng(stem + "-instances.png", ids);
  static const cv::Vec3b colours[] = {{0, 0, 255}, {255, 128, 0}, {0, 255, 0}, {255, 0, 255}, {0, 255, 255}};
  cv::Mat3b out = photo.clone();
  for (int y = 0; y < photo.rows; ++y)
    for (int x = 0; x < photo.cols; ++x) {
      const int v = instances(y, x);
      if (v <= 0) continue;
      const cv::Vec3b c = colours[(v - 1) % 5];
      const bool border = (x > 0 && instances(y, x - 1) != v) || (y > 0 && instances(y - 1, x) != v) ||
                          (x + 1 < photo.cols && instances(y, x + 1) != v) || (y + 1 < photo.rows && instances(y + 1, x) != v);
      for (int k = 0; k < 3; ++k) out(y, x)[k] = border ? 255 : static_cast<uchar>((photo(y, x)[k] + c[k]) / 2);
    }
  WritePng(stem + ".png", out);
}


TEST(ObjectProposals, TwoObjectsWithoutMasksOnAtLeastFiveOfTheEightSharedPhotos) {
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
    WriteOverlay(e.path().stem().string(), photo, instances, depth);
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
  // 5 of 8 (coffee 0, camera 1, chelsea 0): with tcmonodepth's depth the cup with its saucer (46 %
  // of coffee.png) and the cat (most of chelsea.png) are larger than max_area, and their pieces are
  // not objects (NoPieceOfARegionTooLargeToBeAnObjectIsProposed); until 2026-12-22 those pieces
  // made it 7 of 8, with a cat cut in half along its face.
  EXPECT_GE(with_two, 5);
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
