#include "flowanything/io/flow_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "flowanything/io/file.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"
#include "flowanything/util/rng.h"

namespace fa {
namespace {

using testing::RandomFlow;

TEST(Flo, RoundTripIsBitExactAndUnknownMarked) {
  const std::string dir = testing::MakeTempDir("flo");
  cv::Mat2f f = RandomFlow(37, 23, 300, 1);
  f(0, 0) = cv::Vec2f(-0.015625f, 1e-7f);
  cv::Mat1b valid(f.size(), uchar(1));
  valid(5, 7) = 0;
  WriteFlo(dir + "/a.flo", f, valid);
  const cv::Mat2f g = ReadFlo(dir + "/a.flo");
  ASSERT_EQ(g.size(), f.size());
  const cv::Mat1b known = KnownFlowMask(g);
  EXPECT_EQ(known(5, 7), 0);
  EXPECT_EQ(cv::countNonZero(known), static_cast<int>(f.total()) - 1);
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x)
      if (valid(y, x)) {
        ASSERT_EQ(std::memcmp(&f(y, x), &g(y, x), 8), 0);
      }
  // Header: tag 202021.25 ("PIEH"), width, height.
  const auto bytes = ReadFileBytes(dir + "/a.flo");
  EXPECT_EQ(std::string(bytes.begin(), bytes.begin() + 4), "PIEH");
  EXPECT_EQ(bytes.size(), 12u + 37 * 23 * 8);
}

TEST(Flo, RejectsTruncatedWrongTagAndAbsurdSizes) {
  const std::string dir = testing::MakeTempDir("flobad");
  WriteFlo(dir + "/ok.flo", RandomFlow(8, 8, 3, 2));
  auto bytes = ReadFileBytes(dir + "/ok.flo");
  WriteFileBytes(dir + "/trunc.flo", bytes.data(), bytes.size() - 5);
  EXPECT_THROW(ReadFlo(dir + "/trunc.flo"), Error);
  auto wrong = bytes;
  wrong[0] = 'X';
  WriteFileBytes(dir + "/tag.flo", wrong);
  EXPECT_THROW(ReadFlo(dir + "/tag.flo"), Error);
  auto huge = bytes;
  const int32_t big = 2000000000;
  std::memcpy(huge.data() + 4, &big, 4);
  WriteFileBytes(dir + "/huge.flo", huge);
  try {
    ReadFlo(dir + "/huge.flo");
    FAIL() << "absurd dimensions accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("huge.flo"), std::string::npos) << "error must name the file";
  }
  // Random bytes never crash the reader.
  Rng rng(3);
  for (int i = 0; i < 200; ++i) {
    std::vector<unsigned char> junk(rng.NextU64() % 64);
    for (auto& c : junk) c = static_cast<unsigned char>(rng.NextU64());
    if (junk.size() >= 4 && i % 2) std::memcpy(junk.data(), "PIEH", 4);
    WriteFileBytes(dir + "/junk.flo", junk);
    try {
      ReadFlo(dir + "/junk.flo");
    } catch (const Error&) {
    }
  }
}

TEST(KittiFlow, RoundTripNegativeFractionalLargeAndInvalid) {
  const std::string dir = testing::MakeTempDir("kitti");
  cv::Mat2f f(4, 5, cv::Vec2f(0, 0));
  f(0, 0) = {-3.25f, 7.5f};        // negative and fractional, multiples of 1/64
  f(0, 1) = {511.984375f, -512.f};  // the representable extremes
  f(0, 2) = {1000.f, -1000.f};     // beyond: clamped
  f(1, 0) = {0.007f, -0.012f};     // rounds to the nearest 1/64
  cv::Mat1b valid(f.size(), uchar(1));
  valid(2, 3) = 0;
  WriteKittiFlow(dir + "/f.png", f, valid);
  cv::Mat2f g;
  cv::Mat1b v;
  ReadKittiFlow(dir + "/f.png", &g, &v);
  EXPECT_EQ(v(2, 3), 0);
  EXPECT_EQ(cv::countNonZero(v), 19);
  EXPECT_EQ(g(0, 0), cv::Vec2f(-3.25f, 7.5f));
  EXPECT_EQ(g(0, 1), cv::Vec2f(511.984375f, -512.f));
  EXPECT_EQ(g(0, 2), cv::Vec2f(511.984375f, -512.f));
  EXPECT_EQ(g(1, 0), cv::Vec2f(0.f, -0.015625f));
  // Channel order on disk is R = u, G = v (OpenCV's BGR swapped).
  const cv::Mat raw = cv::imread(dir + "/f.png", cv::IMREAD_UNCHANGED);
  EXPECT_EQ(raw.at<cv::Vec3w>(0, 0)[2], static_cast<uint16_t>(-3.25 * 64 + 32768));
  EXPECT_EQ(raw.at<cv::Vec3w>(0, 0)[1], static_cast<uint16_t>(7.5 * 64 + 32768));
  EXPECT_EQ(raw.at<cv::Vec3w>(0, 0)[0], 1);
}

TEST(Pfm, RoundTripOneAndThreeChannelsBottomToTop) {
  const std::string dir = testing::MakeTempDir("pfm");
  cv::Mat1f a(3, 4);
  for (int i = 0; i < 12; ++i) a(i / 4, i % 4) = static_cast<float>(i) - 5.5f;
  a(1, 1) = std::numeric_limits<float>::infinity();
  WritePfm(dir + "/a.pfm", a);
  const cv::Mat b = ReadPfm(dir + "/a.pfm");
  ASSERT_EQ(b.type(), CV_32FC1);
  EXPECT_EQ(std::memcmp(a.data, b.data, 48), 0);
  // Rows are stored bottom to top: the first float after the header is a(2, 0).
  const auto bytes = ReadFileBytes(dir + "/a.pfm");
  float first;
  std::memcpy(&first, bytes.data() + bytes.size() - 48, 4);
  EXPECT_EQ(first, a(2, 0));
  cv::Mat3f c(2, 3);
  for (int i = 0; i < 6; ++i) c(i / 3, i % 3) = cv::Vec3f(i, i + 0.5f, -i);
  WritePfm(dir + "/c.pfm", c);
  const cv::Mat d = ReadPfm(dir + "/c.pfm");
  ASSERT_EQ(d.type(), CV_32FC3);
  EXPECT_EQ(cv::norm(c, d, cv::NORM_INF), 0);
  WriteFileBytes(dir + "/t.pfm", bytes.data(), bytes.size() - 4);
  EXPECT_THROW(ReadPfm(dir + "/t.pfm"), Error);
}

TEST(Pfm, ReadsTheRealMotorcycleDisparity) {
  FA_REQUIRE_SHARED_DATA(data);
  const cv::Mat d = ReadPfm(data + "/stereo/middlebury_motorcycle/disp_left.pfm");
  ASSERT_EQ(d.size(), cv::Size(741, 500));
  // Rows in the right order: the floor (bottom) is nearer, so its disparity is larger than the top's.
  double top = 0, bottom = 0;
  int nt = 0, nb = 0;
  for (int x = 0; x < d.cols; ++x) {
    const float t = d.at<float>(20, x), b = d.at<float>(480, x);
    if (std::isfinite(t)) top += t, ++nt;
    if (std::isfinite(b)) bottom += b, ++nb;
  }
  EXPECT_GT(bottom / nb, top / nt);
}

}  // namespace
}  // namespace fa
