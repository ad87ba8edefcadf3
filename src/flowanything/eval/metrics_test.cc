// Benchmark metrics on hand-made fields (every expected value worked out by hand below), the two
// averaging conventions, folder evaluation with occlusion masks, and the real flow_gt pairs.
#include "flowanything/eval/metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "flowanything/eval/agreement.h"
#include "flowanything/eval/flow_eval.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

// Six pixels, each probing one edge of the definitions (gt -> pred, epe):
//   (0,0): (0,0)   -> (3,4)       epe 5    Fl (gt magnitude 0), >=1, >=3, >=5
//   (1,0): (10,0)  -> (10,0.5)    epe 0.5  nothing
//   (2,0): (100,0) -> (100,4)     epe 4    >=1, >=3; not Fl: 4 < 5 % of 100
//   (0,1): (20,0)  -> (23,0)      epe 3    >=1, >=3; not Fl: Fl needs epe > 3
//   (1,1): (0,1)   -> (0,2)       epe 1    >=1
//   (2,1): (60,80) -> (66,88)     epe 10   Fl (10 > 3 and > 5 % of 100), >=1, >=3, >=5
struct HandField {
  cv::Mat2f gt = cv::Mat2f(2, 3), pred = cv::Mat2f(2, 3);
  HandField() {
    const float g[6][2] = {{0, 0}, {10, 0}, {100, 0}, {20, 0}, {0, 1}, {60, 80}};
    const float p[6][2] = {{3, 4}, {10, 0.5f}, {100, 4}, {23, 0}, {0, 2}, {66, 88}};
    for (int i = 0; i < 6; ++i) {
      gt(i / 3, i % 3) = cv::Vec2f(g[i][0], g[i][1]);
      pred(i / 3, i % 3) = cv::Vec2f(p[i][0], p[i][1]);
    }
  }
};

TEST(Metrics, HandMadeFieldIsExact) {
  const HandField h;
  const FlowCounts c = CountFlowErrors(h.pred, h.gt, cv::Mat1b(2, 3, uchar(1)));
  EXPECT_EQ(c.pixels, 6);
  EXPECT_DOUBLE_EQ(c.epe_sum, 5 + 0.5 + 4 + 3 + 1 + 10);
  EXPECT_EQ(c.outliers, 2);
  EXPECT_EQ(c.over1, 5);
  EXPECT_EQ(c.over3, 4);
  EXPECT_EQ(c.over5, 2);
  const ImageMetrics m = MeansOf(c);
  EXPECT_DOUBLE_EQ(m.epe, 23.5 / 6);
  EXPECT_DOUBLE_EQ(m.fl_all, 100.0 * 2 / 6);
  EXPECT_DOUBLE_EQ(m.px1, 100.0 * 5 / 6);
  EXPECT_DOUBLE_EQ(m.px3, 100.0 * 4 / 6);
  EXPECT_DOUBLE_EQ(m.px5, 100.0 * 2 / 6);
  // The mask selects pixels: only (2,0) and (2,1): epe 4 and 10, one outlier.
  cv::Mat1b right(2, 3, uchar(0));
  right(0, 2) = right(1, 2) = 1;
  const ImageMetrics r = MeansOf(CountFlowErrors(h.pred, h.gt, right));
  EXPECT_DOUBLE_EQ(r.epe, 7.0);
  EXPECT_DOUBLE_EQ(r.fl_all, 50.0);
  EXPECT_DOUBLE_EQ(r.px5, 50.0);
}

// Image A: one pixel, epe 10 on a zero truth (an outlier). Image B: three pixels, epe 0.
// pooled    EPE = 10 / 4 = 2.5,          Fl = 1 / 4 = 25 %
// per-image EPE = (10 + 0) / 2 = 5,      Fl = (100 + 0) / 2 = 50 %
// An image with no evaluated pixel counts in neither.
TEST(Metrics, PooledAndPerImageDifferWhereTheyShould) {
  cv::Mat2f gt_a(1, 1, cv::Vec2f(0, 0)), pred_a(1, 1, cv::Vec2f(6, 8));
  cv::Mat2f gt_b(1, 3, cv::Vec2f(1, 1)), pred_b = gt_b.clone();
  std::vector<FlowCounts> per = {CountFlowErrors(pred_a, gt_a, cv::Mat1b(1, 1, uchar(1))),
                                 CountFlowErrors(pred_b, gt_b, cv::Mat1b(1, 3, uchar(1))),
                                 CountFlowErrors(pred_b, gt_b, cv::Mat1b(1, 3, uchar(0)))};
  const SetMetrics s = Summarise(per);
  EXPECT_EQ(s.images, 3);
  EXPECT_EQ(s.images_counted, 2);
  EXPECT_EQ(s.pixels, 4);
  EXPECT_DOUBLE_EQ(s.epe.pooled, 2.5);
  EXPECT_DOUBLE_EQ(s.epe.per_image, 5.0);
  EXPECT_DOUBLE_EQ(s.fl_all.pooled, 25.0);
  EXPECT_DOUBLE_EQ(s.fl_all.per_image, 50.0);
  EXPECT_DOUBLE_EQ(s.px1.pooled, 25.0);
  EXPECT_DOUBLE_EQ(s.px5.per_image, 50.0);
  // Equal-size images with equal pixel counts: the conventions agree.
  const SetMetrics same = Summarise({per[1], per[1]});
  EXPECT_DOUBLE_EQ(same.epe.pooled, same.epe.per_image);
  EXPECT_TRUE(std::isnan(Summarise({per[2]}).epe.pooled));
}

// Folders matched by name across formats, a KITTI-style sparse truth, and occlusion masks.
TEST(Metrics, FolderEvaluationWithMasksAndMixedFormats) {
  const std::string root = testing::MakeTempDir("eval-folders");
  fs::create_directories(root + "/gt/scene");
  fs::create_directories(root + "/pred/scene");
  fs::create_directories(root + "/occ/scene");
  const HandField h;
  // Image "a": the hand field as .flo truth vs .npy prediction, occluded = the right column.
  WriteFlowFile(root + "/gt/scene/a.flo", h.gt);
  WriteFlowFile(root + "/pred/scene/a.npy", h.pred);
  cv::Mat1b occ_a(2, 3, uchar(0));
  occ_a(0, 2) = occ_a(1, 2) = 255;
  WritePng(root + "/occ/scene/a.png", occ_a);
  // Image "b": KITTI PNG truth with one pixel not valid; prediction off by (0, 2) everywhere.
  cv::Mat2f gt_b(2, 2, cv::Vec2f(1, 0)), pred_b(2, 2, cv::Vec2f(1, 2));
  cv::Mat1b valid_b(2, 2, uchar(1));
  valid_b(1, 1) = 0;
  WriteFlowFile(root + "/gt/scene/b.png", gt_b, valid_b);
  WriteFlowFile(root + "/pred/scene/b.flo", pred_b);
  WritePng(root + "/occ/scene/b.png", cv::Mat1b(2, 2, uchar(0)));
  WriteFlowFile(root + "/pred/extra.flo", pred_b);  // no truth: ignored

  int unmatched = 0;
  const auto items = MatchEvalInputs(root + "/pred", root + "/gt", "", root + "/occ", &unmatched);
  ASSERT_EQ(items.size(), 2u);
  EXPECT_EQ(items[0].name, "scene/a");
  EXPECT_EQ(unmatched, 1);
  const EvalResult r = Evaluate(items);
  // a: 6 px, epe sum 23.5; b: 3 valid px, epe 2 each (>= 1, not >= 3).
  EXPECT_EQ(r.all.pixels, 9);
  EXPECT_DOUBLE_EQ(r.all.epe.pooled, (23.5 + 6) / 9);
  EXPECT_DOUBLE_EQ(r.all.epe.per_image, (23.5 / 6 + 2) / 2);
  EXPECT_DOUBLE_EQ(r.all.fl_all.pooled, 100.0 * 2 / 9);
  EXPECT_DOUBLE_EQ(r.all.px1.pooled, 100.0 * 8 / 9);
  // noc: a's left two columns (epe 5, 0.5, 3, 1) and all of b; occ: a's right column (4, 10).
  ASSERT_TRUE(r.has_occ);
  EXPECT_EQ(r.noc.pixels, 7);
  EXPECT_DOUBLE_EQ(r.noc.epe.pooled, (9.5 + 6) / 7);
  EXPECT_EQ(r.occ.pixels, 2);
  EXPECT_EQ(r.occ.images_counted, 1);
  EXPECT_DOUBLE_EQ(r.occ.epe.pooled, 7.0);
  EXPECT_DOUBLE_EQ(r.occ.fl_all.per_image, 50.0);

  const nlohmann::json j = EvalJson(r);
  for (const char* k : {"epe", "fl_all", "px1", "px3", "px5"}) {
    ASSERT_TRUE(j.contains(k)) << k;
    EXPECT_TRUE(j[k].contains("pooled") && j[k].contains("per_image")) << k;
  }
  EXPECT_DOUBLE_EQ(j["epe"]["pooled"].get<double>(), r.all.epe.pooled);
  EXPECT_DOUBLE_EQ(j["regions"]["occ"]["epe"]["pooled"].get<double>(), 7.0);
  EXPECT_EQ(j["per_image"].size(), 2u);
  const std::string table = EvalTable(r, true);
  EXPECT_NE(table.find("pooled"), std::string::npos);
  EXPECT_NE(table.find("per-image"), std::string::npos);
  EXPECT_NE(table.find("scene/b"), std::string::npos);
}

TEST(Metrics, MismatchesAreErrorsNamingTheFile) {
  const std::string root = testing::MakeTempDir("eval-bad");
  WriteFlowFile(root + "/gt.flo", cv::Mat2f(4, 5, cv::Vec2f(1, 1)));
  WriteFlowFile(root + "/small.flo", cv::Mat2f(4, 4, cv::Vec2f(1, 1)));
  try {
    EvaluateItem(MatchEvalInputs(root + "/small.flo", root + "/gt.flo", "", "")[0]);
    FAIL() << "size mismatch accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("small.flo"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("4x4"), std::string::npos) << e.what();
  }
  // A prediction with unknown pixels where the truth is valid.
  cv::Mat1b hole(4, 5, uchar(1));
  hole(2, 2) = 0;
  WriteFlowFile(root + "/holey.flo", cv::Mat2f(4, 5, cv::Vec2f(1, 1)), hole);
  EXPECT_THROW(EvaluateItem(MatchEvalInputs(root + "/holey.flo", root + "/gt.flo", "", "")[0]), Error);
  // A mask of the wrong size, and a folder against a file.
  WritePng(root + "/mask.png", cv::Mat1b(3, 3, uchar(255)));
  EXPECT_THROW(EvaluateItem(MatchEvalInputs(root + "/gt.flo", root + "/gt.flo", root + "/mask.png", "")[0]), Error);
  EXPECT_THROW(MatchEvalInputs(root, root + "/gt.flo", "", ""), Error);
  // A truth without a prediction.
  fs::create_directories(root + "/p");
  fs::create_directories(root + "/g");
  WriteFlowFile(root + "/g/x.flo", cv::Mat2f(2, 2, cv::Vec2f(0, 0)));
  try {
    MatchEvalInputs(root + "/p", root + "/g", "", "");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("x.flo"), std::string::npos) << e.what();
  }
}

// Occlusion masks for some images of a set but not all: the noc / occ figures would pool a subset,
// so the set is refused, naming the image without one.
TEST(Metrics, OcclusionMasksForSomeImagesOnlyAreRefused) {
  const std::string root = testing::MakeTempDir("eval-occ");
  for (const char* n : {"a", "b"}) WriteFlowFile(root + "/" + n + ".flo", cv::Mat2f(4, 5, cv::Vec2f(1, 1)));
  WritePng(root + "/a_occ.png", cv::Mat1b(4, 5, uchar(0)));
  std::vector<EvalItem> items(2);
  items[0] = {"a", FileRef::File(root + "/a.flo"), FileRef::File(root + "/a.flo"), {}, FileRef::File(root + "/a_occ.png"), {}};
  items[1] = {"b", FileRef::File(root + "/b.flo"), FileRef::File(root + "/b.flo"), {}, {}, {}};
  try {
    Evaluate(items);
    FAIL() << "mixed occlusion masks accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("b.flo"), std::string::npos) << e.what();
  }
  items[1].occ = FileRef::File(root + "/a_occ.png");
  EXPECT_TRUE(Evaluate(items).has_occ);
}

// The three real pairs: each truth read by ReadFlowFile must explain its frames. Warping frame 2
// by it brings the photometric error far below zero flow (data/README.md: KITTI 16.4 vs 41.2,
// Sintel 2.61 vs 10.09, RubberWhale 1.40 vs 5.71 mean absolute error on 0..255), and the truth
// evaluated against itself is zero under every metric.
struct RealPair {
  const char* dir;
  const char* img1;
  const char* img2;
  const char* flow;
  double gt_mae, zero_mae;
};

TEST(Metrics, RealPairsReadRightAndEvaluateToZeroAgainstThemselves) {
  FA_REQUIRE_SHARED_DATA(data);
  const RealPair pairs[] = {
      {"kitti_pair", "frame1.png", "frame2.png", "flow_gt.png", 16.4, 41.2},
      {"sintel_alley", "frame_0001.png", "frame_0002.png", "frame_0001.flo", 2.61, 10.09},
      {"middlebury_rubberwhale", "rubberwhale1.png", "rubberwhale2.png", "flow_gt_oftk.flo", 1.40, 5.71},
  };
  for (const RealPair& p : pairs) {
    SCOPED_TRACE(p.dir);
    const std::string dir = data + "/flow_gt/" + p.dir + "/";
    const FlowField gt = ReadFlowFile(dir + p.flow);
    const cv::Mat3b img1 = ReadPhoto(dir + p.img1), img2 = ReadPhoto(dir + p.img2);
    ASSERT_EQ(gt.flow.size(), img1.size());
    ASSERT_GT(cv::countNonZero(gt.valid), 1000);
    const cv::Mat3f warped = WarpToSource(img2, gt.flow);
    cv::Mat3f a, b;
    img1.convertTo(a, CV_32F);
    img2.convertTo(b, CV_32F);
    double e_gt = 0, e_zero = 0;
    long n = 0;
    for (int y = 0; y < gt.flow.rows; ++y)
      for (int x = 0; x < gt.flow.cols; ++x) {
        if (!gt.valid(y, x)) continue;
        for (int c = 0; c < 3; ++c) {
          e_gt += std::abs(a(y, x)[c] - warped(y, x)[c]);
          e_zero += std::abs(a(y, x)[c] - b(y, x)[c]);
        }
        ++n;
      }
    e_gt /= 3.0 * n;
    e_zero /= 3.0 * n;
    std::cout << p.dir << ": MAE with ground truth " << e_gt << ", zero flow " << e_zero << "\n";
    EXPECT_LT(e_gt, 0.45 * e_zero) << "the truth must explain the frames far better than zero flow";
    EXPECT_NEAR(e_gt, p.gt_mae, 0.05 * p.gt_mae);
    EXPECT_NEAR(e_zero, p.zero_mae, 0.05 * p.zero_mae);

    const EvalResult self = Evaluate(MatchEvalInputs(dir + p.flow, dir + p.flow, "", ""));
    EXPECT_EQ(self.all.pixels, cv::countNonZero(gt.valid));
    EXPECT_EQ(self.all.epe.pooled, 0.0);
    EXPECT_EQ(self.all.epe.per_image, 0.0);
    EXPECT_EQ(self.all.fl_all.pooled, 0.0);
    EXPECT_EQ(self.all.px1.pooled, 0.0);
    // A one-pixel shift of the truth: EPE exactly 1 everywhere, every pixel counts for 1px.
    cv::Mat2f shifted = gt.flow.clone();
    for (auto& v : shifted) v[0] += 1;
    const FlowCounts c = CountFlowErrors(shifted, gt.flow, gt.valid);
    EXPECT_NEAR(MeansOf(c).epe, 1.0, 1e-3);
  }
}

}  // namespace
}  // namespace fa
