// The Middlebury colour code (Baker et al. 2011, colorcode.cpp): wheel of 55 colours (RY 15, YG 6,
// GC 4, CB 11, BM 13, MR 6), hue from atan2(-v, -u) / pi, saturation from |F| / max radius.
#include "flowanything/viz/colour_wheel.h"

#include <gtest/gtest.h>

#include <cmath>

#include "flowanything/viz/visualise.h"
#include "flowanything/io/flow_io.h"

namespace fa {
namespace {

// RGB of an 8-bit BGR pixel.
cv::Vec3i Rgb(const cv::Mat3b& img, int y, int x) { return {img(y, x)[2], img(y, x)[1], img(y, x)[0]}; }

// Reference values worked out from colorcode.cpp (integer wheel entries 255 * i / N):
//   right (1, 0):  a = atan2(-0, -1) / pi = -1 -> k = 0, wheel[0] = (255, 0, 0)
//   left (-1, 0):  a = 0 -> fk = 27 -> wheel[27] = CB entry 2 = (0, 255 - 510 / 11, 255) = (0, 209, 255)
//   down (0, 1):   a = -1/2 -> fk = 13.5, between wheel[13] = (255, 221, 0) and wheel[14] = (255, 238, 0)
//                  -> (255, floor(229.5), 0) = (255, 229, 0)
//   up (0, -1):    a = 1/2 -> fk = 40.5, between BM entries 4 and 5: (78, 0, 255), (98, 0, 255) -> (88, 0, 255)
//   zero flow: radius 0 -> 1 - 0 * (1 - col) = 1 -> white.
TEST(ColourWheel, CardinalDirectionsAndZeroMatchMiddlebury) {
  cv::Mat2f f(1, 6);
  f(0, 0) = {1, 0};
  f(0, 1) = {-1, 0};
  f(0, 2) = {0, 1};
  f(0, 3) = {0, -1};
  f(0, 4) = {0, 0};
  f(0, 5) = {kUnknownFlow, kUnknownFlow};
  const cv::Mat3b c = FlowToColour(f);  // max radius among known pixels: 1
  EXPECT_EQ(Rgb(c, 0, 0), cv::Vec3i(255, 0, 0)) << "right";
  EXPECT_EQ(Rgb(c, 0, 1), cv::Vec3i(0, 209, 255)) << "left";
  EXPECT_EQ(Rgb(c, 0, 2), cv::Vec3i(255, 229, 0)) << "down";
  EXPECT_EQ(Rgb(c, 0, 3), cv::Vec3i(88, 0, 255)) << "up";
  EXPECT_EQ(Rgb(c, 0, 4), cv::Vec3i(255, 255, 255)) << "zero flow";
  EXPECT_EQ(Rgb(c, 0, 5), cv::Vec3i(0, 0, 0)) << "unknown";
}

// Normalisation: by the image's largest radius, or a fixed --max-flow; beyond the radius the
// colour darkens to 0.75 of the wheel colour.
TEST(ColourWheel, NormalisationAndOutOfRange) {
  cv::Mat2f f(1, 2);
  f(0, 0) = {-2, 0};  // left, half of the maximum radius
  f(0, 1) = {4, 0};   // right, the maximum
  const cv::Mat3b by_max = FlowToColour(f);
  // left at radius 0.5: 255 * (1 - 0.5 * (1 - col)): (127, 232, 255) from (0, 209, 255).
  EXPECT_EQ(Rgb(by_max, 0, 0), cv::Vec3i(127, 232, 255));
  EXPECT_EQ(Rgb(by_max, 0, 1), cv::Vec3i(255, 0, 0));
  const cv::Mat3b fixed = FlowToColour(f, 2.0);
  EXPECT_EQ(Rgb(fixed, 0, 0), cv::Vec3i(0, 209, 255));        // radius exactly 1
  EXPECT_EQ(Rgb(fixed, 0, 1), cv::Vec3i(191, 0, 0));          // radius 2: 0.75 * 255
  // A known-mask excludes pixels from both the colour and the maximum.
  cv::Mat1b known(1, 2, uchar(1));
  known(0, 1) = 0;
  const cv::Mat3b masked = FlowToColour(f, 0, known);
  EXPECT_EQ(Rgb(masked, 0, 0), cv::Vec3i(0, 209, 255));
  EXPECT_EQ(Rgb(masked, 0, 1), cv::Vec3i(0, 0, 0));
}

// Every one of the 55 wheel entries, hit exactly at its own angle, has colorcode.cpp's integer
// value; the hue walks the segments in order RY, YG, GC, CB, BM, MR.
TEST(ColourWheel, AllFiftyFiveEntries) {
  const int n[6] = {15, 6, 4, 11, 13, 6};
  std::vector<cv::Vec3i> want;
  for (int i = 0; i < n[0]; ++i) want.push_back({255, 255 * i / n[0], 0});
  for (int i = 0; i < n[1]; ++i) want.push_back({255 - 255 * i / n[1], 255, 0});
  for (int i = 0; i < n[2]; ++i) want.push_back({0, 255, 255 * i / n[2]});
  for (int i = 0; i < n[3]; ++i) want.push_back({0, 255 - 255 * i / n[3], 255});
  for (int i = 0; i < n[4]; ++i) want.push_back({255 * i / n[4], 0, 255});
  for (int i = 0; i < n[5]; ++i) want.push_back({255, 0, 255 - 255 * i / n[5]});
  ASSERT_EQ(want.size(), 55u);
  cv::Mat2f f(1, 55);
  for (int k = 0; k < 55; ++k) {
    // fk = (a + 1) / 2 * 54 = k  ->  a = 2k / 54 - 1; (-u, -v) points at angle a * pi.
    const double ang = (2.0 * k / 54 - 1) * M_PI;
    f(0, k) = cv::Vec2f(static_cast<float>(-std::cos(ang)), static_cast<float>(-std::sin(ang)));
  }
  const cv::Mat3b c = FlowToColour(f, 1.0001);  // radius just inside 1 whatever the float rounding
  for (int k = 0; k < 55; ++k) {
    const cv::Vec3i got = Rgb(c, 0, k);
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(got[ch], want[k][ch], 1) << "entry " << k;  // float angle rounding
  }
}

TEST(ErrorColour, KittiDevkitScale) {
  cv::Mat2f gt(1, 5, cv::Vec2f(0, 0)), pred(1, 5, cv::Vec2f(0, 0));
  gt(0, 1) = {100, 0};
  pred(0, 1) = {104, 0};  // epe 4: n = min(4/3, 20*4/100 = 0.8) = 0.8 -> [0.5, 1): not an outlier
  pred(0, 2) = {3.5, 0};  // gt 0: n = 3.5 / 3 = 1.17 -> [1, 2): outlier
  pred(0, 3) = {60, 0};   // n = 20 -> [16, inf)
  cv::Mat1b valid(1, 5, uchar(1)), occ(1, 5, uchar(0));
  valid(0, 4) = 0;
  occ(0, 3) = 1;
  const cv::Mat3b e = FlowErrorColour(pred, gt, valid, occ);
  EXPECT_EQ(Rgb(e, 0, 0), cv::Vec3i(49, 54, 149));
  EXPECT_EQ(Rgb(e, 0, 1), cv::Vec3i(224, 243, 248));
  EXPECT_EQ(Rgb(e, 0, 2), cv::Vec3i(254, 224, 144));
  EXPECT_EQ(Rgb(e, 0, 3), cv::Vec3i(165 / 2, 0, 38 / 2));  // occluded: halved
  EXPECT_EQ(Rgb(e, 0, 4), cv::Vec3i(0, 0, 0));             // invalid
}

TEST(SampleGrid, SixLabelledTilesInPlace) {
  const cv::Size s(64, 48);
  cv::Mat3b img1(s, cv::Vec3b(10, 20, 30)), img2(s, cv::Vec3b(40, 50, 60));
  cv::Mat2f flow(s, cv::Vec2f(1, 0));
  cv::Mat1b valid(s, uchar(1)), occ(s, uchar(0)), hole(s, uchar(0));
  valid(40, 60) = 0;
  occ(40, 60) = 1;
  hole(40, 60) = 1;
  const cv::Mat3b g = SampleGrid(img1, img2, flow, valid, occ, hole);
  ASSERT_EQ(g.size(), cv::Size(3 * s.width, 2 * s.height));
  const int y = 40, x = 60;  // below the labels
  EXPECT_EQ(g(y, x - 10), img1(0, 0));
  EXPECT_EQ(g(y, s.width + x - 10), img2(0, 0));
  EXPECT_EQ(Rgb(g, y, 2 * s.width + x - 10), cv::Vec3i(255, 0, 0));  // flow right at full radius
  EXPECT_EQ(Rgb(g, y, 2 * s.width + x), cv::Vec3i(0, 0, 0));         // not valid: black
  EXPECT_EQ(g(s.height + y, x), cv::Vec3b(0, 0, 0));                  // valid tile
  EXPECT_EQ(g(s.height + y, x - 10), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(g(s.height + y, s.width + x), cv::Vec3b(255, 255, 255));  // occ tile
  EXPECT_EQ(g(s.height + y, 2 * s.width + x), cv::Vec3b(255, 255, 255));  // hole tile
  EXPECT_EQ(g(s.height + y, 2 * s.width + x - 10), cv::Vec3b(0, 0, 0));
}

}  // namespace
}  // namespace fa
