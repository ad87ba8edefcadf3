// The Sintel and KITTI listers, and the two lists built on them: evaluation's
// (estimation/benchmarks.h) and training's (train/flow_datasets.h) hold the same pairs in the same
// order.
#include "flowanything/datasets/benchmark_pairs.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "flowanything/estimation/benchmarks.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/train/flow_datasets.h"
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

TEST(BenchmarkPairs, SintelInSceneAndFrameOrder) {
  const std::string root = MakeSintel();
  for (const std::string& r : {root, root + "/training"}) {
    const std::vector<FlowPairFiles> v = ListSintelPairs(r, "final");
    ASSERT_EQ(v.size(), 4u);
    EXPECT_EQ(v[0].scene + "/" + v[0].frame, "a_1/frame_0001");
    EXPECT_EQ(v[1].scene + "/" + v[1].frame, "a_1/frame_0002");
    EXPECT_EQ(v[2].scene + "/" + v[2].frame, "b_2/frame_0001");
    EXPECT_EQ(v[0].img1, root + "/training/final/a_1/frame_0001.png");
    EXPECT_EQ(v[0].img2, root + "/training/final/a_1/frame_0002.png");
    EXPECT_EQ(v[0].flow, root + "/training/flow/a_1/frame_0001.flo");
    EXPECT_EQ(v[0].occ, root + "/training/occlusions/a_1/frame_0001.png");
    EXPECT_EQ(v[2].occ, "");
  }
  fs::remove(root + "/training/flow/b_2/frame_0002.flo");
  try {
    ListSintelPairs(root, "clean");
    FAIL() << "a missing flow was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("b_2/frame_0002.flo"), std::string::npos) << e.what();
  }
}

TEST(BenchmarkPairs, KittiFirstFramesInOrder) {
  const std::string root = MakeKitti();
  const std::vector<FlowPairFiles> v = ListKittiPairs(root);
  ASSERT_EQ(v.size(), 3u);
  EXPECT_EQ(v[0].frame, "000000_10");
  EXPECT_EQ(v[2].frame, "000002_10");
  EXPECT_EQ(v[1].img2, root + "/training/image_2/000001_11.png");
  EXPECT_EQ(v[1].flow, root + "/training/flow_occ/000001_10.png");
  EXPECT_EQ(v[0].noc, root + "/training/flow_noc/000000_10.png");
  EXPECT_EQ(v[1].noc, "");
  fs::remove(root + "/training/image_2/000001_11.png");
  EXPECT_THROW(ListKittiPairs(root), Error);
}

// Evaluation (and the trainer's validation) and training read the same pairs in the same order.
TEST(BenchmarkPairs, EvaluationAndTrainingListsAgree) {
  const std::string sintel = MakeSintel(), kitti = MakeKitti();
  for (const std::string pass : {"clean", "final"}) {
    const std::vector<BenchmarkPair> eval = ListBenchmark(BenchmarkKind::kSintel, sintel, pass);
    const std::vector<train::SampleRef> training = train::ListSamples({"sintel-" + pass, sintel, 1});
    ASSERT_EQ(eval.size(), training.size());
    for (size_t i = 0; i < eval.size(); ++i) {
      EXPECT_EQ(training[i].name, "sintel/" + pass + "/" + eval[i].name);
      EXPECT_EQ(training[i].img1.path, eval[i].img1);
      EXPECT_EQ(training[i].img2.path, eval[i].img2);
      EXPECT_EQ(training[i].flow.path, eval[i].gt);
    }
  }
  const std::vector<BenchmarkPair> eval = ListBenchmark(BenchmarkKind::kKitti, kitti);
  const std::vector<train::SampleRef> training = train::ListSamples({"kitti", kitti, 1});
  ASSERT_EQ(eval.size(), training.size());
  for (size_t i = 0; i < eval.size(); ++i) {
    EXPECT_EQ(training[i].name, "kitti/" + eval[i].name);
    EXPECT_EQ(training[i].img1.path, eval[i].img1);
    EXPECT_EQ(training[i].img2.path, eval[i].img2);
    EXPECT_EQ(training[i].flow.path, eval[i].gt);
  }
}

}  // namespace
}  // namespace fa
