// The fill budget: no sample fills more than --max-fill; redraws are deterministic.
#include "flowanything/scene/fill_budget.h"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>

#include "flowanything/dataset/manifest.h"
#include "flowanything/generator/pair_generator.h"
#include "flowanything/io/image_io.h"
#include "flowanything/scene/demo_scene.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/parallel.h"

namespace fa {
namespace {

TEST(FillBudget, ScaleMotionScalesTranslationAndAngle) {
  const Rigid3 m = Rigid3::FromEuler(0.2, -0.1, 0.3, 0.02, -0.04, 0.01);
  const Rigid3 h = ScaleMotion(m, 0.5);
  EXPECT_NEAR(cv::norm(h.t - m.t * 0.5), 0, 1e-12);
  cv::Mat a, b;
  cv::Rodrigues(cv::Mat(m.R), a);
  cv::Rodrigues(cv::Mat(h.R), b);
  EXPECT_NEAR(cv::norm(b - a * 0.5), 0, 1e-9);
  EXPECT_NEAR(cv::norm(ScaleMotion(m, 1).R - m.R), 0, 1e-9);
}

TEST(FillBudget, NoSampleExceedsMaxFillAndRedrawsAreDeterministic) {
  const DemoScene demo = MakeDemoScene(160, 120);
  GeneratorOptions o;
  o.ranges = MotionRanges::Preset("driving").Scaled(3.0);  // violent motions: much leaves the frame
  o.budget.max_fill = 0.08;
  const ImageScene scene(demo.image, MakeSceneDepth(demo.depth, DepthKind::kDepth, 1.0, "demo"), demo.intrinsics, o);
  int adjusted = 0;
  for (uint64_t seed = 0; seed < 8; ++seed) {
    const Pair unbudgeted = scene.Render(scene.MotionFor(seed));
    const Pair p = scene.Sample(seed);
    EXPECT_LE(p.stats.hole_fraction, o.budget.max_fill) << "seed " << seed;
    EXPECT_DOUBLE_EQ(p.fill.fill_fraction, p.stats.hole_fraction);
    if (unbudgeted.stats.hole_fraction > o.budget.max_fill) {
      ++adjusted;
      EXPECT_TRUE(p.fill.redraws > 0 || p.fill.motion_scale < 1) << "seed " << seed;
    } else {
      EXPECT_EQ(p.fill.redraws, 0);
      EXPECT_EQ(p.fill.motion_scale, 1.0);
    }
    // The same seed gives the same sample, whatever the thread count.
    SetNumThreads(1);
    const Pair again = scene.Sample(seed);
    SetNumThreads(0);
    EXPECT_EQ(cv::norm(again.img2, p.img2, cv::NORM_INF), 0.0);
    EXPECT_EQ(again.fill.redraws, p.fill.redraws);
    EXPECT_EQ(again.fill.motion_scale, p.fill.motion_scale);
  }
  EXPECT_GE(adjusted, 3) << "the budget must have had work to do";
}

TEST(FillBudget, TheManifestRecordsIt) {
  const std::string dir = testing::MakeTempDir("budget");
  std::string err;
  ASSERT_EQ(testing::RunCliBinary("generate --max-fill 0.05 --range tz:-0.6,-0.5 --pairs-per-image 3 --out " + dir, &err), 0) << err;
  const std::vector<nlohmann::json> lines = ReadManifestFile(dir + "/manifest.jsonl");
  ASSERT_EQ(lines.size(), 3u);
  for (const nlohmann::json& j : lines) {
    EXPECT_LE(j["fill_fraction"].get<double>(), 0.05) << j.dump();
    EXPECT_DOUBLE_EQ(j["fill_fraction"].get<double>(), j["stats"]["hole_fraction"].get<double>());
    EXPECT_TRUE(j["motion_redraws"].get<int>() > 0 || j["motion_scale"].get<double>() < 1) << j.dump();
  }
  EXPECT_NE(err.find("--max-fill"), std::string::npos) << err;
}

}  // namespace
}  // namespace fa
