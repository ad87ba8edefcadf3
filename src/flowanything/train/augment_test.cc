// Augmentation: after every spatial transform the flow still explains the pair (img1(x) =
// img2(x + F(x))), sparse points land where they should, colour jitter follows PIL's arithmetic, and
// the output is a pure function of the seed.
#include "flowanything/train/augment.h"

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "flowanything/train/colour_jitter.h"
#include "flowanything/train/sparse_resize.h"
#include "flowanything/train/train_test_helpers.h"
#include "flowanything/util/error.h"

namespace fa::train {
namespace {

constexpr int kW = 320, kH = 240, kCh = 160, kCw = 224;

RawSample DensePair(uint64_t seed = 7) {
  RawSample r;
  testing::SyntheticPair(kW, kH, seed, &r.img1, &r.img2, &r.flow);
  r.valid = cv::Mat1f(kH, kW, 1.f);
  return r;
}

// Mean absolute error of img1 against img2 sampled at x + F(x) (bilinear) over valid pixels whose
// target lies inside img2.
double WarpError(const cv::Mat3b& img1, const cv::Mat3b& img2, const cv::Mat2f& flow, const cv::Mat1f& valid, int* count = nullptr) {
  cv::Mat3f src;
  img2.convertTo(src, CV_32F);
  double sum = 0;
  int n = 0;
  for (int y = 0; y < img1.rows; ++y)
    for (int x = 0; x < img1.cols; ++x) {
      if (valid(y, x) == 0.f) continue;
      const float tx = x + flow(y, x)[0], ty = y + flow(y, x)[1];
      if (tx < 0 || ty < 0 || tx > img2.cols - 1 || ty > img2.rows - 1) continue;
      cv::Mat3f px;
      cv::getRectSubPix(src, cv::Size(1, 1), cv::Point2f(tx, ty), px);
      for (int c = 0; c < 3; ++c) sum += std::abs(px(0, 0)[c] - img1(y, x)[c]);
      ++n;
    }
  if (count) *count = n;
  return n ? sum / (3.0 * n) : 1e9;
}

AugmentOptions Geometric() {
  AugmentOptions o;
  o.crop_h = kCh;
  o.crop_w = kCw;
  o.color_jitter = false;
  o.eraser_prob = 0;
  o.asymmetric_color_prob = 0;
  o.spatial_prob = 0;
  o.stretch_prob = 0;
  o.h_flip_prob = 0;
  o.v_flip_prob = 0;
  return o;
}

TEST(Augment, DenseSpatialTransformsKeepTheFlowExplainingThePair) {
  const RawSample raw = DensePair();
  const double base = WarpError(raw.img1, raw.img2, raw.flow, raw.valid);
  EXPECT_LT(base, 1.0);
  struct Case {
    const char* name;
    AugmentOptions o;
  };
  std::vector<Case> cases;
  AugmentOptions o = Geometric();
  cases.push_back({"crop only", o});
  o.spatial_prob = 1;
  o.min_scale = o.max_scale = 0.4;
  cases.push_back({"scale up", o});
  o.min_scale = o.max_scale = -0.3;  // clipped to min_scale
  cases.push_back({"scale down (clipped)", o});
  o.min_scale = -0.2, o.max_scale = 0.5, o.stretch_prob = 1;
  cases.push_back({"stretch", o});
  o = Geometric();
  o.h_flip_prob = 1;
  cases.push_back({"hflip", o});
  o = Geometric();
  o.v_flip_prob = 1;
  cases.push_back({"vflip", o});
  o = Geometric();
  o.spatial_prob = o.stretch_prob = 1, o.h_flip_prob = o.v_flip_prob = 0.5;
  cases.push_back({"all", o});
  for (const Case& c : cases)
    for (uint64_t seed = 1; seed <= 4; ++seed) {
      Rng rng(seed);
      const TrainSample t = Augment(raw, c.o, rng);
      ASSERT_EQ(t.img1.size(), cv::Size(kCw, kCh));
      ASSERT_EQ(t.flow.size(), cv::Size(kCw, kCh));
      int n = 0;
      const double e = WarpError(t.img1, t.img2, t.flow, t.valid, &n);
      EXPECT_GT(n, kCw * kCh / 2) << c.name;
      EXPECT_LT(e, base + 1.5) << c.name << " seed " << seed;
      // Control: the same sample with the flow off by 2 px is clearly worse, so the check can fail.
      cv::Mat2f off = t.flow + cv::Scalar(2, 0);
      EXPECT_GT(WarpError(t.img1, t.img2, off, t.valid), e + 3) << c.name;
    }
}

TEST(Augment, FlipsNegateTheFlowAndScalesScaleIt) {
  const RawSample raw = DensePair();
  AugmentOptions o = Geometric();
  o.h_flip_prob = 1;
  Rng rng(3);
  TrainSample t = Augment(raw, o, rng);
  cv::Mat2f wrong = t.flow.clone();
  wrong.forEach([](cv::Vec2f& f, const int*) { f[0] = -f[0]; });  // the flip without negating u
  EXPECT_GT(WarpError(t.img1, t.img2, wrong, t.valid), WarpError(t.img1, t.img2, t.flow, t.valid) + 3);
  // A constant flow (4, -2): -u after the horizontal flip, -v after the vertical one, times the
  // scale after a resize.
  RawSample c = raw;
  c.flow.setTo(cv::Vec2f(4, -2));
  Rng r1(3);
  t = Augment(c, o, r1);
  EXPECT_EQ(cv::mean(t.flow), cv::Scalar(-4, -2));
  o = Geometric();
  o.v_flip_prob = 1;
  Rng r2(3);
  t = Augment(c, o, r2);
  EXPECT_EQ(cv::mean(t.flow), cv::Scalar(4, 2));
  o = Geometric();
  o.spatial_prob = 1;
  o.min_scale = o.max_scale = 0.5;
  Rng r3(3);
  t = Augment(c, o, r3);
  EXPECT_NEAR(cv::mean(t.flow)[0], 4 * std::sqrt(2.0), 1e-5);
  EXPECT_NEAR(cv::mean(t.flow)[1], -2 * std::sqrt(2.0), 1e-5);
}

RawSample SparsePair(double density, uint64_t seed) {
  RawSample r = DensePair(seed);
  r.sparse = true;
  Rng rng(seed + 100);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      if (rng.Uniform01() >= density) {
        r.valid(y, x) = 0;
        r.flow(y, x) = cv::Vec2f(0, 0);
      }
  return r;
}

TEST(Augment, SparsePointsMapImg1ToImg2AfterResizeFlipAndCrop) {
  const RawSample raw = SparsePair(0.1, 5);
  const double base = WarpError(raw.img1, raw.img2, raw.flow, raw.valid);
  for (int variant = 0; variant < 4; ++variant)
    for (uint64_t seed = 1; seed <= 3; ++seed) {
      AugmentOptions o = Geometric();
      o.spatial_prob = variant >= 1 ? 1 : 0;
      o.min_scale = o.max_scale = variant == 2 ? -0.4 : 0.3;
      o.h_flip_prob = variant == 3 ? 1 : 0;
      Rng rng(seed);
      const TrainSample t = Augment(raw, o, rng);
      ASSERT_EQ(t.img1.size(), cv::Size(kCw, kCh));
      int n = 0;
      const double e = WarpError(t.img1, t.img2, t.flow, t.valid, &n);
      EXPECT_GT(n, 100) << variant;
      EXPECT_LT(e, base + 2.0) << "variant " << variant << " seed " << seed;
      cv::Mat2f off = t.flow + cv::Scalar(0, 2);
      EXPECT_GT(WarpError(t.img1, t.img2, off, t.valid), e + 3);
      for (int y = 0; y < kCh; ++y)
        for (int x = 0; x < kCw; ++x) {
          ASSERT_TRUE(t.valid(y, x) == 0.f || t.valid(y, x) == 1.f);
          if (t.valid(y, x) == 0.f) {
            ASSERT_EQ(t.flow(y, x), cv::Vec2f(0, 0));
          }
        }
    }
}

TEST(Augment, ResizeSparseFlowMapMatchesTheOfficialRule) {
  cv::Mat2f flow(4, 8, cv::Vec2f(0, 0));
  cv::Mat1f valid(4, 8, 0.f);
  auto set = [&](int x, int y, float u, float v) { flow(y, x) = cv::Vec2f(u, v), valid(y, x) = 1; };
  set(0, 1, 1, 1);   // x' = 0: dropped (strict 0 < x')
  set(3, 1, 2, -2);  // x' = round(1.5) = 2 (half to even), y' = round(0.5) = 0: dropped
  set(5, 2, 4, 6);   // x' = round(2.5) = 2, y' = 1
  set(7, 3, 1, 1);   // x' = round(3.5) = 4 = W': dropped
  cv::Mat2f f2;
  cv::Mat1f v2;
  ResizeSparseFlowMap(flow, valid, 0.5, 0.5, &f2, &v2);
  ASSERT_EQ(f2.size(), cv::Size(4, 2));
  EXPECT_EQ(cv::countNonZero(v2), 1);
  EXPECT_EQ(v2(1, 2), 1.f);
  EXPECT_EQ(f2(1, 2), cv::Vec2f(2, 3));
  ResizeSparseFlowMap(flow, valid, 2.0, 1.5, &f2, &v2);
  ASSERT_EQ(f2.size(), cv::Size(16, 6));
  EXPECT_EQ(cv::countNonZero(v2), 3);  // (0, 1) still dropped
  EXPECT_EQ(f2(2, 6), cv::Vec2f(4, -3));  // y' = round(1.5) = 2
  EXPECT_EQ(f2(3, 10), cv::Vec2f(8, 9));
  EXPECT_EQ(f2(4, 14), cv::Vec2f(2, 1.5));  // y' = round(4.5) = 4
}

TEST(Augment, DisabledIsACentreCropOrZeroPadding) {
  RawSample raw = DensePair();
  AugmentOptions o;
  o.crop_h = kCh, o.crop_w = kCw, o.enabled = false;
  Rng rng(1);
  const TrainSample t = Augment(raw, o, rng);
  const cv::Rect centre((kW - kCw) / 2, (kH - kCh) / 2, kCw, kCh);
  EXPECT_EQ(cv::norm(t.img1, raw.img1(centre), cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(t.flow, raw.flow(centre), cv::NORM_INF), 0);
  o.crop_h = kH + 16, o.crop_w = kW + 8;
  for (bool sparse : {false, true}) {
    raw.sparse = sparse;
    const TrainSample p = Augment(raw, o, rng);
    ASSERT_EQ(p.img1.size(), cv::Size(kW + 8, kH + 16));
    EXPECT_EQ(cv::norm(p.img1(cv::Rect(0, 0, kW, kH)), raw.img1, cv::NORM_INF), 0);
    EXPECT_EQ(cv::countNonZero(p.valid), kW * kH);
    EXPECT_EQ(cv::norm(p.img2.rowRange(kH, kH + 16), cv::NORM_INF), 0);
  }
}

TEST(Augment, SmallImagesStillGiveTheCrop) {
  RawSample raw = DensePair();
  AugmentOptions o = DefaultAugmentFor("kitti", kH + 40, kW + 64);  // both sides larger than the image
  for (bool sparse : {false, true}) {
    raw.sparse = sparse;
    for (uint64_t seed = 1; seed <= 6; ++seed) {
      Rng rng(seed);
      const TrainSample t = Augment(raw, o, rng);
      EXPECT_EQ(t.img1.size(), cv::Size(kW + 64, kH + 40));
      EXPECT_EQ(t.valid.size(), cv::Size(kW + 64, kH + 40));
    }
  }
}

TEST(Augment, SameSeedSameBytesOtherSeedOtherBytes) {
  for (bool sparse : {false, true}) {
    const RawSample raw = sparse ? SparsePair(0.2, 9) : DensePair(9);
    const AugmentOptions o = DefaultAugmentFor(sparse ? "kitti" : "sintel", kCh, kCw);
    Rng a(42), b(42), c(43);
    const TrainSample x = Augment(raw, o, a), y = Augment(raw, o, b), z = Augment(raw, o, c);
    EXPECT_EQ(cv::norm(x.img1, y.img1, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(x.img2, y.img2, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(x.flow, y.flow, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(x.valid, y.valid, cv::NORM_INF), 0);
    EXPECT_GT(cv::norm(x.img1, z.img1, cv::NORM_INF), 0);
  }
}

TEST(Augment, EraserPaintsImg2OnlyInItsTruncatedMeanColour) {
  const RawSample raw = DensePair();
  AugmentOptions o = Geometric();
  o.eraser_prob = 1;
  o.crop_h = kH, o.crop_w = kW;  // crop = image: no resize, crop at 0
  const cv::Scalar m = cv::mean(raw.img2);
  const cv::Vec3b colour(static_cast<uchar>(m[0]), static_cast<uchar>(m[1]), static_cast<uchar>(m[2]));
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    Rng rng(seed);
    const TrainSample t = Augment(raw, o, rng);
    EXPECT_EQ(cv::norm(t.img1, raw.img1, cv::NORM_INF), 0);  // img1 untouched
    int changed = 0, painted = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        if (t.img2(y, x) == raw.img2(y, x)) continue;
        ++changed;
        painted += t.img2(y, x) == colour;
      }
    EXPECT_EQ(painted, changed);
    EXPECT_LT(changed, 2 * 100 * 100);  // at most two boxes under 100 x 100
    EXPECT_GT(changed, 0);
  }
}

TEST(ColorJitter, PilArithmetic) {
  cv::Mat3b img(1, 4);
  img(0, 0) = cv::Vec3b(201, 100, 0);
  img(0, 1) = cv::Vec3b(255, 255, 255);
  img(0, 2) = cv::Vec3b(10, 20, 30);
  img(0, 3) = cv::Vec3b(255, 0, 0);
  cv::Mat3b b = img.clone();
  AdjustBrightness(b, 0.5);  // trunc(f * v)
  EXPECT_EQ(b(0, 0), cv::Vec3b(100, 50, 0));
  EXPECT_EQ(b(0, 1), cv::Vec3b(127, 127, 127));
  b = img.clone();
  AdjustBrightness(b, 1.3);  // clamped
  EXPECT_EQ(b(0, 0), cv::Vec3b(255, 130, 0));
  // L of each pixel, PIL's integer formula.
  EXPECT_EQ(PilLuma(201, 100, 0), (201 * 19595 + 100 * 38470 + 0x8000) >> 16);
  EXPECT_EQ(PilLuma(255, 255, 255), 255);
  b = img.clone();
  AdjustSaturation(b, 0.0);  // the L image
  for (int x = 0; x < 4; ++x) {
    const int l = PilLuma(img(0, x)[0], img(0, x)[1], img(0, x)[2]);
    EXPECT_EQ(b(0, x), cv::Vec3b(l, l, l));
  }
  b = img.clone();
  AdjustContrast(b, 0.0);  // the mean of L, int(mean + 0.5)
  int sum = 0;
  for (int x = 0; x < 4; ++x) sum += PilLuma(img(0, x)[0], img(0, x)[1], img(0, x)[2]);
  const int m = static_cast<int>(sum / 4.0 + 0.5);
  EXPECT_EQ(b(0, 2), cv::Vec3b(m, m, m));
  b = img.clone();
  AdjustContrast(b, 2.0);  // m + 2 (v - m), truncated toward zero, clamped
  EXPECT_EQ(b(0, 2)[0], std::max(0, static_cast<int>(m + 2.f * (10 - m))));
  // Hue: pure red H = 0; + 85 (hue_factor 85.5 / 255 -> uint8 85) is pure green; -85 (wraps to
  // 171) gives PIL's (6, 0, 255): i = 4, f = 171 * 6 / 255 - 4, t = round(255 f) = 6. A grey pixel
  // has no hue.
  b = img.clone();
  AdjustHue(b, 85.5 / 255);
  EXPECT_EQ(b(0, 3), cv::Vec3b(0, 255, 0));
  EXPECT_EQ(b(0, 1), cv::Vec3b(255, 255, 255));
  b = img.clone();
  AdjustHue(b, -85.5 / 255);
  EXPECT_EQ(b(0, 3), cv::Vec3b(6, 0, 255));
  // Hue 0: the HSV round trip of PIL is within a few levels.
  b = img.clone();
  AdjustHue(b, 0);
  EXPECT_LE(cv::norm(b, img, cv::NORM_INF), 3);
}

TEST(ColorJitter, DrawsInTorchvisionRanges) {
  Rng rng(5);
  bool orders_differ = false;
  for (int i = 0; i < 200; ++i) {
    const ColorJitterParams p = DrawColorJitter(rng, 0.4, 0.4, 0.4, 0.5 / 3.14);
    EXPECT_GE(p.brightness, 0.6);
    EXPECT_LE(p.brightness, 1.4);
    EXPECT_GE(p.saturation, 0.6);
    EXPECT_LE(std::abs(p.hue), 0.5 / 3.14);
    std::array<int, 4> sorted = p.order;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_EQ(sorted, (std::array<int, 4>{0, 1, 2, 3}));
    orders_differ = orders_differ || p.order != std::array<int, 4>{0, 1, 2, 3};
  }
  EXPECT_TRUE(orders_differ);
}

TEST(ColorJitter, SymmetricJitterChangesBothImagesAlike) {
  // Symmetric (dense with asymmetric p 0, sparse always): equal inputs give equal outputs.
  RawSample raw;
  raw.img1 = testing::Texture(64, 48, 3);
  raw.img2 = raw.img1.clone();
  raw.flow = cv::Mat2f(48, 64, cv::Vec2f(0, 0));
  raw.valid = cv::Mat1f(48, 64, 1.f);
  AugmentOptions o = DefaultAugmentFor("fa", 32, 48);
  o.asymmetric_color_prob = 0, o.eraser_prob = 0;
  for (uint64_t seed = 1; seed < 5; ++seed) {
    Rng rng(seed);
    const TrainSample t = Augment(raw, o, rng);
    EXPECT_EQ(cv::norm(t.img1, t.img2, cv::NORM_INF), 0);
    EXPECT_GT(cv::norm(t.img1, raw.img1(cv::Rect(0, 0, 48, 32)), cv::NORM_INF), 0);
  }
  o.asymmetric_color_prob = 1;
  Rng rng(1);
  const TrainSample t = Augment(raw, o, rng);
  EXPECT_GT(cv::norm(t.img1, t.img2, cv::NORM_INF), 0);
}

TEST(AugmentOptions, DefaultsAndChecks) {
  EXPECT_DOUBLE_EQ(DefaultAugmentFor("chairs", 368, 496).max_scale, 1.0);
  EXPECT_DOUBLE_EQ(DefaultAugmentFor("things", 400, 720).min_scale, -0.4);
  EXPECT_DOUBLE_EQ(DefaultAugmentFor("sintel-final", 368, 768).max_scale, 0.6);
  EXPECT_DOUBLE_EQ(DefaultAugmentFor("hd1k", 368, 768).min_scale, -0.5);
  EXPECT_DOUBLE_EQ(DefaultAugmentFor("spring", 540, 960).max_scale, -0.8);
  EXPECT_EQ(DefaultAugmentFor("kitti", 288, 960).crop_w, 960);
  AugmentOptions o;
  EXPECT_NO_THROW(o.Check());
  o.crop_h = 0;
  EXPECT_THROW(o.Check(), OptionError);
  o = AugmentOptions();
  o.min_scale = 1, o.max_scale = 0;
  EXPECT_THROW(o.Check(), OptionError);
  o = AugmentOptions();
  o.h_flip_prob = 1.5;
  EXPECT_THROW(o.Check(), OptionError);
}

}  // namespace
}  // namespace fa::train
