// The listers of datasets/ on tiny folders built here: Sintel, KITTI and Middlebury in order with
// their masks, a generated webdataset read in place, and the one list that training, validation
// and evaluation share (ListBenchmark is ListSamples of the benchmark's kind).
#include "flowanything/datasets/listers.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <opencv2/core.hpp>

#include "flowanything/datasets/benchmarks.h"
#include "flowanything/datasets/list_samples.h"
#include "flowanything/io/file.h"
#include "flowanything/io/file_ref.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

void Touch(const std::string& path) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << "x";
}

// Two scenes of 3 frames in both passes, scene b before scene a on disk order; occlusions for a only.
std::string MakeSintel() {
  const std::string root = testing::MakeTempDir("sintel-pairs");
  for (const char* scene : {"b_2", "a_1"})
    for (int i = 1; i <= 3; ++i) {
      const std::string f = "frame_000" + std::to_string(i);
      for (const char* pass : {"clean", "final"}) Touch(root + "/training/" + pass + "/" + scene + "/" + f + ".png");
      if (i < 3) Touch(root + "/training/flow/" + scene + "/" + f + ".flo");
      if (i < 3 && std::string(scene) == "a_1") Touch(root + "/training/occlusions/" + scene + "/" + f + ".png");
    }
  return root;
}

std::string MakeKitti() {
  const std::string root = testing::MakeTempDir("kitti-pairs");
  for (const char* id : {"000002", "000000", "000001"}) {
    Touch(root + "/training/image_2/" + std::string(id) + "_10.png");
    Touch(root + "/training/image_2/" + std::string(id) + "_11.png");
    Touch(root + "/training/flow_occ/" + std::string(id) + "_10.png");
    if (std::string(id) != "000001") Touch(root + "/training/flow_noc/" + std::string(id) + "_10.png");
  }
  Touch(root + "/training/flow_occ/000003_11.png");  // not a first frame
  return root;
}

TEST(Listers, SintelInSceneAndFrameOrder) {
  const std::string root = MakeSintel();
  for (const std::string& r : {root, root + "/training"}) {
    const std::vector<SampleRef> v = ListSintel(r, false, true);
    ASSERT_EQ(v.size(), 4u);
    EXPECT_EQ(v[0].id, "a_1/frame_0001");
    EXPECT_EQ(v[1].id, "a_1/frame_0002");
    EXPECT_EQ(v[2].id, "b_2/frame_0001");
    EXPECT_EQ(v[0].name, "sintel/final/a_1/frame_0001");
    EXPECT_EQ(v[0].img1.path, root + "/training/final/a_1/frame_0001.png");
    EXPECT_EQ(v[0].img2.path, root + "/training/final/a_1/frame_0002.png");
    EXPECT_EQ(v[0].flow.path, root + "/training/flow/a_1/frame_0001.flo");
    EXPECT_FALSE(v[0].flow.IsMember());
    EXPECT_EQ(v[0].occ.path, root + "/training/occlusions/a_1/frame_0001.png");
    EXPECT_TRUE(v[2].occ.empty());
  }
  EXPECT_EQ(ListSintel(root, true, true).size(), 8u);  // clean, then final
  EXPECT_EQ(ListSintel(root, true, true)[0].name, "sintel/clean/a_1/frame_0001");
  fs::remove(root + "/training/flow/b_2/frame_0002.flo");
  try {
    ListSintel(root, true, false);
    FAIL() << "a missing flow was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("b_2/frame_0002.flo"), std::string::npos) << e.what();
  }
}

TEST(Listers, KittiFirstFramesInOrder) {
  const std::string root = MakeKitti();
  const std::vector<SampleRef> v = ListKitti(root);
  ASSERT_EQ(v.size(), 3u);
  EXPECT_EQ(v[0].id, "000000_10");
  EXPECT_EQ(v[2].id, "000002_10");
  EXPECT_EQ(v[0].name, "kitti/000000_10");
  EXPECT_TRUE(v[0].sparse);
  EXPECT_EQ(v[1].img2.path, root + "/training/image_2/000001_11.png");
  EXPECT_EQ(v[1].flow.path, root + "/training/flow_occ/000001_10.png");
  EXPECT_EQ(v[0].noc.path, root + "/training/flow_noc/000000_10.png");
  EXPECT_TRUE(v[1].noc.empty());
  fs::remove(root + "/training/image_2/000001_11.png");
  EXPECT_THROW(ListKitti(root), Error);
}

// Middlebury's other-gt-flow scenes in sorted order; a scene without both frames is left out.
TEST(Listers, MiddleburyScenesWithGroundTruth) {
  const std::string root = testing::MakeTempDir("middlebury");
  for (const char* s : {"Venus", "RubberWhale", "Dimetrodon"}) {
    Touch(root + "/other-gt-flow/" + s + "/flow10.flo");
    Touch(root + "/other-data/" + s + "/frame10.png");
    if (std::string(s) != "Venus") Touch(root + "/other-data/" + s + "/frame11.png");
  }
  Touch(root + "/other-data/Beanbags/frame10.png");  // no ground truth: not listed
  Touch(root + "/other-data/Beanbags/frame11.png");
  const std::vector<SampleRef> v = ListMiddlebury(root);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_EQ(v[0].id, "Dimetrodon");
  EXPECT_EQ(v[1].id, "RubberWhale");
  EXPECT_EQ(v[1].name, "middlebury/RubberWhale");
  EXPECT_EQ(v[1].img1.path, root + "/other-data/RubberWhale/frame10.png");
  EXPECT_EQ(v[1].img2.path, root + "/other-data/RubberWhale/frame11.png");
  EXPECT_EQ(v[1].flow.path, root + "/other-gt-flow/RubberWhale/flow10.flo");
  const std::vector<SampleRef> bench = ListBenchmark(BenchmarkKind::kMiddlebury, root);
  ASSERT_EQ(bench.size(), 2u);
  EXPECT_EQ(bench[1].flow, v[1].flow);
  EXPECT_EQ(bench[1].dataset, "middlebury");
  try {
    ListBenchmark(BenchmarkKind::kMiddlebury, testing::MakeTempDir("middlebury-empty"));
    FAIL() << "an empty folder was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("other-gt-flow"), std::string::npos) << e.what();
  }
}

// Evaluation (and the trainer's validation) and training read the same pairs in the same order:
// ListBenchmark is ListSamples of the benchmark's kind.
TEST(Listers, EvaluationAndTrainingListsAgree) {
  const std::string sintel = MakeSintel(), kitti = MakeKitti();
  for (const std::string pass : {"clean", "final"}) {
    const std::vector<SampleRef> eval = ListBenchmark(BenchmarkKind::kSintel, sintel, pass);
    const std::vector<SampleRef> training = ListSamples("sintel-" + pass, sintel);
    ASSERT_EQ(eval.size(), training.size());
    for (size_t i = 0; i < eval.size(); ++i) {
      EXPECT_EQ(training[i].name, "sintel/" + pass + "/" + eval[i].id);
      EXPECT_EQ(training[i].img1, eval[i].img1);
      EXPECT_EQ(training[i].img2, eval[i].img2);
      EXPECT_EQ(training[i].flow, eval[i].flow);
      EXPECT_EQ(training[i].occ, eval[i].occ);
    }
  }
  EXPECT_THROW(ListBenchmark(BenchmarkKind::kSintel, sintel, "albedo"), OptionError);
  const std::vector<SampleRef> eval = ListBenchmark(BenchmarkKind::kKitti, kitti);
  const std::vector<SampleRef> training = ListSamples("kitti", kitti);
  ASSERT_EQ(eval.size(), training.size());
  for (size_t i = 0; i < eval.size(); ++i) {
    EXPECT_EQ(training[i].name, "kitti/" + eval[i].id);
    EXPECT_EQ(training[i].img1, eval[i].img1);
    EXPECT_EQ(training[i].flow, eval[i].flow);
    EXPECT_EQ(training[i].noc, eval[i].noc);
  }
  EXPECT_EQ(ParseBenchmarkKind("middlebury"), BenchmarkKind::kMiddlebury);
  EXPECT_THROW(ParseBenchmarkKind("chairs"), OptionError);
  EXPECT_THROW(ListSamples("nope", kitti), OptionError);
  EXPECT_THROW(ListSamples("kitti", kitti + "/missing"), Error);
}

// A webdataset generated dataset: every file a member of its tar, referred to by byte range and
// read in place; valid and occ when the manifest names them; nothing extracted.
TEST(Listers, GeneratedWebdatasetMembersInPlace) {
  const std::string root = testing::MakeTempDir("generated-wds");
  const cv::Mat2f flow(6, 8, cv::Vec2f(1.5f, -2.f));
  cv::Mat1b occ(6, 8, uchar(0));
  occ(2, 3) = 1;
  std::string manifest;
  {
    TarWriter tar(root + "/shard-000000.tar");
    for (const std::string id : {"b_000", "a_000"}) {
      const cv::Mat3b img(6, 8, cv::Vec3b(id == "a_000" ? 10 : 20, 30, 40));
      tar.Add(id + ".img1.png", EncodePng(img));
      tar.Add(id + ".img2.png", EncodePng(img));
      tar.Add(id + ".flow.flo", EncodeFlo(flow));
      tar.Add(id + ".occ.png", EncodeMaskPng(occ * 255));
      manifest += "{\"id\": \"" + id + "\", \"shard\": \"shard-000000.tar\", \"files\": {\"img1\": \"" + id +
                  ".img1.png\", \"img2\": \"" + id + ".img2.png\", \"flow\": \"" + id + ".flow.flo\", \"occ\": \"" + id +
                  ".occ.png\"}}\n";
    }
    tar.Finish();
  }
  WriteFileBytes(root + "/manifest.jsonl", manifest.data(), manifest.size());
  const std::vector<SampleRef> v = ListBenchmark(BenchmarkKind::kGenerated, root);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_EQ(v[0].id, "b_000");  // manifest order
  EXPECT_EQ(v[0].name, "fa/b_000");
  EXPECT_EQ(v[0].dataset, "generated");
  for (const FileRef* f : {&v[1].img1, &v[1].img2, &v[1].flow, &v[1].occ}) {
    EXPECT_TRUE(f->IsMember());
    EXPECT_EQ(f->path, root + "/shard-000000.tar");
  }
  EXPECT_TRUE(v[1].valid.empty());
  EXPECT_EQ(v[1].flow.Describe(), root + "/shard-000000.tar:a_000.flow.flo");
  EXPECT_EQ(ReadPhotoRef(v[1].img1)(1, 1), cv::Vec3b(10, 30, 40));
  EXPECT_EQ(ReadFlowRef(v[1].flow).flow(5, 7), cv::Vec2f(1.5f, -2.f));
  EXPECT_EQ(cv::countNonZero(ReadMaskRef(v[1].occ)), 1);
  EXPECT_EQ(ListSamples("fa", root)[1].flow, v[1].flow);
  int entries = 0;
  for (const auto& e : fs::directory_iterator(root)) entries += e.exists();
  EXPECT_EQ(entries, 2);  // the tar and the manifest: nothing extracted
}

}  // namespace
}  // namespace fa
