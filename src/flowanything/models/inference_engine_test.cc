// Input preparation and output mapping shared by both engines (no model needed).
#include "flowanything/models/inference_engine.h"

#include <gtest/gtest.h>

#include "flowanything/models/network_models.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

// B = 10 + x, G = 100 + y, R = 200 (capped), so channel order and orientation are visible.
cv::Mat3b Coded(int w, int h) {
  cv::Mat3b m(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m(y, x) = cv::Vec3b(uchar(10 + x), uchar(100 + y), 200);
  return m;
}

float At(const Tensor& t, int c, int y, int x) {
  const int64_t h = t.Dim(2), w = t.Dim(3);
  return t.values[(c * h + y) * w + x];
}

TEST(PrepareImage, PadsToTheMultipleByMirroringAndKeepsPixelsInPlace) {
  InputSpec s;
  s.fit = InputSpec::Fit::kPad;
  s.multiple = 14;
  s.rgb = false;
  s.scale = 1.0;
  const PreparedImage p = PrepareImage(Coded(30, 17), s);
  EXPECT_EQ(p.tensor.shape, (std::vector<int64_t>{1, 3, 28, 42}));
  EXPECT_EQ(p.content, cv::Size(30, 17));
  EXPECT_EQ(p.source, cv::Size(30, 17));
  EXPECT_FLOAT_EQ(At(p.tensor, 0, 5, 7), 17.f);    // B = 10 + x
  EXPECT_FLOAT_EQ(At(p.tensor, 1, 5, 7), 105.f);   // G = 100 + y
  EXPECT_FLOAT_EQ(At(p.tensor, 0, 3, 30), 39.f);   // mirrored: column 30 = column 29
  EXPECT_FLOAT_EQ(At(p.tensor, 0, 3, 31), 38.f);   // column 31 = column 28
  EXPECT_FLOAT_EQ(At(p.tensor, 1, 17, 0), 116.f);  // row 17 = row 16
}

TEST(PrepareImage, NormalisesPerChannelInTheDeclaredOrder) {
  InputSpec s;
  s.fit = InputSpec::Fit::kPad;
  s.rgb = true;
  s.scale = 1.0 / 255;
  s.mean = {0.485, 0.456, 0.406};
  s.std = {0.229, 0.224, 0.225};
  const cv::Mat3b img = Coded(8, 6);
  const PreparedImage p = PrepareImage(img, s);
  // Tensor channel 0 is R (image channel 2) in RGB order.
  EXPECT_NEAR(At(p.tensor, 0, 2, 3), (200 / 255.0 - 0.485) / 0.229, 1e-5);
  EXPECT_NEAR(At(p.tensor, 1, 2, 3), (102 / 255.0 - 0.456) / 0.224, 1e-5);
  EXPECT_NEAR(At(p.tensor, 2, 2, 3), (13 / 255.0 - 0.406) / 0.225, 1e-5);
}

TEST(PrepareImage, ResizesToAFixedSizeOrTheShortSideAtAMultiple) {
  InputSpec s;
  s.fit = InputSpec::Fit::kResize;
  s.width = 320;
  s.height = 192;
  PreparedImage p = PrepareImage(Coded(741, 500), s);
  EXPECT_EQ(p.tensor.shape, (std::vector<int64_t>{1, 3, 192, 320}));
  EXPECT_EQ(p.content, cv::Size(320, 192));
  s.fit = InputSpec::Fit::kShortSide;
  s.short_side = 518;
  s.multiple = 14;
  p = PrepareImage(Coded(741, 500), s);
  EXPECT_EQ(p.tensor_size.height % 14, 0);
  EXPECT_EQ(p.tensor_size.width % 14, 0);
  EXPECT_GE(p.tensor_size.height, 518);
  EXPECT_NEAR(static_cast<double>(p.tensor_size.width) / p.tensor_size.height, 741.0 / 500, 0.03);
}

TEST(MapToSource, CropsThePaddingAndResizesBack) {
  InputSpec s;
  s.fit = InputSpec::Fit::kPad;
  s.multiple = 8;
  const PreparedImage p = PrepareImage(Coded(13, 9), s);
  ASSERT_EQ(p.tensor_size, cv::Size(16, 16));
  cv::Mat1f grid(16, 16);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) grid(y, x) = 100.f * y + x;
  const cv::Mat1f back = MapToSource(grid, p);
  ASSERT_EQ(back.size(), cv::Size(13, 9));
  for (int y = 0; y < 9; ++y)
    for (int x = 0; x < 13; ++x) ASSERT_FLOAT_EQ(back(y, x), 100.f * y + x);
}

TEST(PlaneOf, AcceptsOneMapAndNamesTheModelOtherwise) {
  Tensor t({1, 1, 3, 4});
  EXPECT_EQ(PlaneOf(t, "m.pt", "output").size(), cv::Size(4, 3));
  EXPECT_EQ(PlaneOf(Tensor({3, 4}), "m.pt", "output").size(), cv::Size(4, 3));
  try {
    PlaneOf(Tensor({1, 2, 3, 4}), "/models/m.pt", "depth model output");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/models/m.pt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("1x2x3x4"), std::string::npos) << e.what();
  }
}

TEST(LoadEngine, MissingFilesAndUnknownTypesNameTheFile) {
  EXPECT_THROW(LoadEngine("/nonexistent/model.onnx", 1), Error);
  EXPECT_THROW(EngineKindForPath("weights.bin"), Error);
  EXPECT_EQ(EngineKindForPath("a/b/M.ONNX"), EngineKind::kOnnx);
  EXPECT_EQ(EngineKindForPath("big-lama.pt"), EngineKind::kTorchScript);
  try {
    LoadEngine("/nonexistent/model.onnx", 1);
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/model.onnx"), std::string::npos);
  }
}

TEST(DepthPresets, KindsAreDeclaredAndSizesCanBeOverridden) {
  const DepthPreset tc = FindDepthPreset("tcmonodepth");
  EXPECT_EQ(tc.input.width, 320);
  EXPECT_EQ(tc.input.height, 192);
  EXPECT_DOUBLE_EQ(tc.input.scale, 1.0);  // 0..255, not divided
  EXPECT_TRUE(tc.input.rgb);
  const DepthPreset da = FindDepthPreset("depth-anything-v2@686x518");
  EXPECT_EQ(da.input.width, 686);
  EXPECT_EQ(da.input.height, 518);
  EXPECT_NEAR(da.input.mean[0], 0.485, 1e-12);
  EXPECT_THROW(FindDepthPreset("depth-anything-v2@690x518"), Error);  // not a multiple of 14
  EXPECT_THROW(FindDepthPreset("midas"), Error);
  EXPECT_EQ(FindDepthPreset("depth-anything-v2-metric").output, DepthKind::kDepth);
}

TEST(InstancesFromMasks, ScoreThresholdMinimumAreaAndBestScoreFirst) {
  const cv::Size size(20, 10);
  cv::Mat1f left(size, 0.f), all(size, 1.f), right(size, 0.f), dot(size, 0.f);
  left(cv::Rect(0, 0, 10, 10)).setTo(0.9f);
  right(cv::Rect(8, 0, 12, 10)).setTo(0.7f);
  dot(cv::Rect(15, 5, 1, 1)).setTo(1.f);
  SegOptions o;
  o.score_threshold = 0.5;
  o.min_area = 0.05;  // 10 pixels
  const cv::Mat1i ids = InstancesFromMasks({left, all, right, dot}, {0.6f, 0.3f, 0.8f, 0.95f}, o);
  // right (0.8) first -> 1, left (0.6) keeps its pixels not taken -> 2, all (0.3) below the
  // threshold, dot (0.95) below the minimum area.
  EXPECT_EQ(ids(0, 9), 1);
  EXPECT_EQ(ids(0, 7), 2);
  EXPECT_EQ(ids(5, 15), 1);
  double lo, hi;
  cv::minMaxLoc(ids, &lo, &hi);
  EXPECT_EQ(hi, 2);
}

TEST(InstancesFromLabels, RenumbersByAreaAndDropsSmallRegions) {
  cv::Mat1f labels(10, 10, 0.f);
  labels(cv::Rect(0, 0, 3, 3)).setTo(7);   // 9 px
  labels(cv::Rect(5, 0, 5, 10)).setTo(3);  // 50 px
  labels(9, 0) = 9;                        // 1 px
  SegOptions o;
  o.min_area = 0.05;
  const cv::Mat1i ids = InstancesFromLabels(labels, o);
  EXPECT_EQ(ids(0, 6), 1);
  EXPECT_EQ(ids(0, 0), 2);
  EXPECT_EQ(ids(9, 0), 0);
}

}  // namespace
}  // namespace fa
