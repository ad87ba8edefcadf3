#include "flowanything/scene/segments.h"

#include <gtest/gtest.h>

#include <set>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowanything/io/file.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

TEST(Segments, ReadsInstanceIdsAndBinaryMasks) {
  const std::string dir = testing::MakeTempDir("masks");
  cv::Mat1b ids(20, 30, uchar(0));
  ids(cv::Rect(2, 2, 5, 5)).setTo(3);
  ids(cv::Rect(10, 2, 5, 5)).setTo(7);
  ASSERT_TRUE(cv::imwrite(dir + "/ids.png", ids));
  const cv::Mat1i r = ReadInstanceMask(dir + "/ids.png", ids.size());
  EXPECT_EQ(r(3, 3), 3);
  EXPECT_EQ(r(3, 11), 7);
  cv::Mat1b binary(20, 30, uchar(0));
  binary(cv::Rect(0, 0, 4, 4)).setTo(255);
  ASSERT_TRUE(cv::imwrite(dir + "/bin.png", binary));
  const cv::Mat1i b = ReadInstanceMask(dir + "/bin.png", binary.size());
  EXPECT_EQ(b(1, 1), 1);
  EXPECT_EQ(cv::countNonZero(b), 16);
  cv::Mat1w wide(20, 30, uint16_t(0));
  wide(5, 5) = 300;
  ASSERT_TRUE(cv::imwrite(dir + "/w.png", wide));
  EXPECT_EQ(ReadInstanceMask(dir + "/w.png", wide.size())(5, 5), 300);
  EXPECT_THROW(ReadInstanceMask(dir + "/ids.png", cv::Size(31, 20)), Error);
  WriteFileBytes(dir + "/junk.png", "junk", 4);
  EXPECT_THROW(ReadInstanceMask(dir + "/junk.png", ids.size()), Error);
}

TEST(Segments, PicksByMinimumAreaThenLargestOrRandom) {
  cv::Mat1i inst(100, 100, 0);
  inst(cv::Rect(0, 0, 10, 10)).setTo(5);    // 100 px
  inst(cv::Rect(20, 0, 20, 20)).setTo(2);   // 400 px
  inst(cv::Rect(50, 0, 15, 15)).setTo(9);   // 225 px
  inst(cv::Rect(80, 80, 2, 2)).setTo(4);    // 4 px: below 0.5 % of 10000
  ObjectPick pick;
  pick.max_objects = 2;
  const Segmentation s = PickObjects(inst, pick, 0);
  ASSERT_EQ(s.count(), 2);
  EXPECT_EQ(s.objects[0].instance, 2);
  EXPECT_EQ(s.objects[1].instance, 9);
  EXPECT_EQ(s.labels(5, 25), 1);
  EXPECT_EQ(s.labels(5, 55), 2);
  EXPECT_EQ(s.labels(5, 5), 0);
  pick.max_objects = 10;
  EXPECT_EQ(PickObjects(inst, pick, 0).count(), 3) << "the 4-pixel instance is below the minimum area";
  pick.order = ObjectOrder::kRandom;
  pick.max_objects = 1;
  std::set<int> chosen;
  for (uint64_t seed = 0; seed < 20; ++seed) chosen.insert(PickObjects(inst, pick, seed).objects[0].instance);
  EXPECT_EQ(chosen, (std::set<int>{2, 5, 9})) << "random picks reach every eligible instance";
  EXPECT_EQ(PickObjects(inst, pick, 3).objects[0].instance, PickObjects(inst, pick, 3).objects[0].instance);
}

TEST(Segments, DepthProposalsFindWhatStandsInFront) {
  cv::Mat1f p(120, 160, 0.1f);
  p(cv::Rect(30, 40, 30, 40)).setTo(0.6f);   // clearly in front
  p(cv::Rect(100, 50, 25, 25)).setTo(0.3f);  // in front too, less
  p(cv::Rect(5, 5, 2, 2)).setTo(0.9f);       // a speck: removed by the opening
  const cv::Mat1i inst = ProposeObjectsFromDepth(p, 0.1, 0.9);
  EXPECT_EQ(inst(60, 45), 1);   // larger region first
  EXPECT_EQ(inst(62, 112), 2);
  EXPECT_EQ(inst(6, 6), 0);
  EXPECT_EQ(inst(100, 10), 0);  // the background
}

}  // namespace
}  // namespace fa
