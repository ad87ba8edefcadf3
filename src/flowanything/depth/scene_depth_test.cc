#include "flowanything/depth/scene_depth.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include <opencv2/imgcodecs.hpp>

#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

TEST(SceneDepth, MetricDepthSpansTheScenesRealRange) {
  cv::Mat1f z(4, 4, 2.f);
  z(0, 0) = 10.f;
  const SceneDepth d = MakeSceneDepth(z, DepthKind::kDepth, 1.0, "t");
  EXPECT_TRUE(d.metric);
  EXPECT_DOUBLE_EQ(d.p_max, 0.5);
  EXPECT_NEAR(d.p_min, 0.1, 1e-7);
  EXPECT_FLOAT_EQ(d.disparity(1, 1), 0.5f);
  // Scale applies to the file value: 16-bit millimetres with scale 0.001 give metres.
  const SceneDepth mm = MakeSceneDepth(z * 1000, DepthKind::kDepth, 0.001, "t");
  EXPECT_NEAR(mm.p_max, 0.5, 1e-6);
  const SceneDepth disp = MakeSceneDepth(cv::Mat1f(2, 2, 4.f), DepthKind::kDisparity, 0.5, "t");
  EXPECT_DOUBLE_EQ(disp.p_max, 2.0);  // one depth: plane 0 holds it exactly
}

TEST(SceneDepth, RelativeInverseDepthMapsAffinelyToTheDesignRange) {
  cv::Mat1f r(1, 3);
  r << 3.f, 5.f, 7.f;
  const SceneDepth d = MakeSceneDepth(r, DepthKind::kInverse, 1.0, "t");
  EXPECT_FALSE(d.metric);
  EXPECT_NEAR(d.disparity(0, 0), kRelativePMin, 1e-7);
  EXPECT_NEAR(d.disparity(0, 2), kRelativePMax, 1e-7);
  EXPECT_NEAR(d.disparity(0, 1), 0.5 * (kRelativePMin + kRelativePMax), 1e-6);
}

TEST(SceneDepth, InvalidValuesTakeTheFarthestValidNeighbour) {
  cv::Mat1f z(3, 5, 4.f);
  z(1, 0) = 1.f;  // a near pixel beside the hole
  z(1, 1) = 0.f;
  z(1, 2) = std::numeric_limits<float>::quiet_NaN();
  z(1, 3) = -1.f;
  z(2, 4) = std::numeric_limits<float>::infinity();
  const SceneDepth d = MakeSceneDepth(z, DepthKind::kDepth, 1.0, "t");
  for (const cv::Point p : {cv::Point(1, 1), cv::Point(2, 1), cv::Point(3, 1), cv::Point(4, 2)})
    EXPECT_FLOAT_EQ(d.disparity(p), 0.25f) << p;  // from the far (z = 4) neighbours, not z = 1
  EXPECT_NEAR(d.invalid_fraction, 4.0 / 15, 1e-12);
}

TEST(SceneDepth, AllInvalidIsAnErrorNamingTheSource) {
  cv::Mat1f z(3, 3, 0.f);
  z(0, 0) = std::numeric_limits<float>::quiet_NaN();
  try {
    MakeSceneDepth(z, DepthKind::kDepth, 1.0, "depth.png");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("depth.png"), std::string::npos);
  }
}

TEST(DepthFile, Reads16BitPng8BitPngPfmAndFloatTiff) {
  const std::string dir = testing::MakeTempDir("depthfile");
  cv::Mat1w w16(2, 3, uint16_t(1234));
  w16(0, 0) = 65535;
  ASSERT_TRUE(cv::imwrite(dir + "/d16.png", w16));
  cv::Mat1f r = ReadDepthFile(dir + "/d16.png");
  EXPECT_TRUE(std::isnan(r(0, 0))) << "65535 in 16-bit depth is the sensors' no-reading code";
  EXPECT_EQ(r(1, 2), 1234.f);
  EXPECT_EQ(ReadDepthFile(dir + "/d16.png", DepthKind::kInverse)(0, 0), 65535.f) << "relative inverse depth keeps its maximum";
  EXPECT_TRUE(std::isnan(ReadDepthFile(dir + "/d16.png", DepthKind::kDisparity)(0, 0)));
  cv::Mat1b w8(2, 3, uchar(200));
  ASSERT_TRUE(cv::imwrite(dir + "/d8.png", w8));
  EXPECT_EQ(ReadDepthFile(dir + "/d8.png")(1, 1), 200.f);
  cv::Mat1f f(2, 3, 1.5f);
  f(1, 0) = 0.25f;
  WritePfm(dir + "/d.pfm", f);
  EXPECT_EQ(ReadDepthFile(dir + "/d.pfm")(1, 0), 0.25f);
  ASSERT_TRUE(cv::imwrite(dir + "/d.tiff", f));
  EXPECT_EQ(ReadDepthFile(dir + "/d.tiff")(1, 0), 0.25f);
  // Grey saved as RGB is accepted; real colour is not.
  cv::Mat3b grey(2, 2, cv::Vec3b(9, 9, 9)), colour(2, 2, cv::Vec3b(1, 2, 3));
  ASSERT_TRUE(cv::imwrite(dir + "/g.png", grey));
  ASSERT_TRUE(cv::imwrite(dir + "/c.png", colour));
  EXPECT_EQ(ReadDepthFile(dir + "/g.png")(0, 0), 9.f);
  EXPECT_THROW(ReadDepthFile(dir + "/c.png"), Error);
}

TEST(ImageIo, GreyRgbaAnd16BitPhotosBecome8BitBgrWithANote) {
  const std::string dir = testing::MakeTempDir("photo");
  ASSERT_TRUE(cv::imwrite(dir + "/g.png", cv::Mat1b(4, 4, uchar(77))));
  ASSERT_TRUE(cv::imwrite(dir + "/a.png", cv::Mat4b(4, 4, cv::Vec4b(1, 2, 3, 4))));
  ASSERT_TRUE(cv::imwrite(dir + "/w.png", cv::Mat_<cv::Vec3w>(4, 4, cv::Vec3w(65535, 0, 257 * 100))));
  std::string note;
  EXPECT_EQ(ReadPhoto(dir + "/g.png", &note)(1, 1), cv::Vec3b(77, 77, 77));
  EXPECT_NE(note.find("grey"), std::string::npos);
  EXPECT_EQ(ReadPhoto(dir + "/a.png", &note)(1, 1), cv::Vec3b(1, 2, 3));
  EXPECT_NE(note.find("alpha"), std::string::npos);
  EXPECT_EQ(ReadPhoto(dir + "/w.png", &note)(1, 1), cv::Vec3b(255, 0, 100));
  EXPECT_NE(note.find("16-bit"), std::string::npos);
  EXPECT_THROW(ReadPhoto(dir + "/none.png"), Error);
}

// Colour-guided completion: an unknown pixel takes the depth of the neighbour of the nearest
// colour (so a foreground edge keeps the foreground's depth), within the radius only.
TEST(DepthCompletion, TakesTheDepthOfTheNeighbourOfTheNearestColourWithinTheRadius) {
  cv::Mat3b image(8, 12, cv::Vec3b(200, 200, 200));  // left: near and white; right: far and dark
  image(cv::Rect(6, 0, 6, 8)).setTo(cv::Vec3b(20, 30, 40));
  cv::Mat1f z(8, 12, 4.f);
  z(cv::Rect(0, 0, 6, 8)).setTo(1.f);
  z(3, 5) = 0;  // unknown, white: next to both sides
  z(3, 6) = 0;  // unknown, dark
  z(cv::Rect(0, 7, 12, 1)).setTo(0);  // a whole row without depth
  SceneDepth d = MakeSceneDepth(z, DepthKind::kDepth, 1.0, "z");
  ASSERT_FALSE(d.known.empty());
  const SceneDepth c = CompleteDepthByColour(image, d, 2);
  EXPECT_FLOAT_EQ(c.disparity(3, 5), 1.f);
  EXPECT_FLOAT_EQ(c.disparity(3, 6), 0.25f);
  EXPECT_FLOAT_EQ(c.disparity(7, 2), 1.f);
  EXPECT_FLOAT_EQ(c.disparity(7, 9), 0.25f);
  EXPECT_TRUE(c.known.empty()) << "everything was within the radius";
  // Rows 5..7 unknown: row 6 is 2 px from a value, row 7 3 px.
  z(cv::Rect(0, 5, 12, 3)).setTo(0);
  d = MakeSceneDepth(z, DepthKind::kDepth, 1.0, "z");
  const SceneDepth c1 = CompleteDepthByColour(image, d, 1);
  ASSERT_FALSE(c1.known.empty());
  EXPECT_EQ(c1.known(5, 3), 1);
  EXPECT_EQ(c1.known(6, 3), 0);
  EXPECT_EQ(c1.known(7, 3), 0);
  const SceneDepth c2 = CompleteDepthByColour(image, d, 2);
  ASSERT_FALSE(c2.known.empty());
  EXPECT_EQ(c2.known(6, 3), 1);
  EXPECT_EQ(c2.known(7, 3), 0);
}

}  // namespace
}  // namespace fa
