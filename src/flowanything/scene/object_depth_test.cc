#include "flowanything/scene/object_depth.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "flowanything/util/error.h"

namespace fa {
namespace {

// A 40 x 20 px object at depth 2 seen with f = 100 px is 0.8 wide: its slab is depth 1.6..2.4.
// Its outer ring ramps to the background's depth 20 as a blurred monocular depth map does, one
// pixel is nearer than the slab, one has no depth; a second object keeps its own slab. The first
// object's interior (eroded by 20 / 8 = 2 px) still holds ring pixels at the background's depth,
// so only the slab's back bounds its ring; the second's far pixel is inside its interior.
TEST(ObjectDepth, ObjectsAreHeldToASlabAsDeepAsTheyAreWide) {
  cv::Mat1f disparity(60, 100, 1.f / 20);
  cv::Mat1b labels(60, 100, uchar(0)), known(60, 100, uchar(255));
  const cv::Rect object(10, 10, 40, 20), ring_inner(13, 13, 34, 14), second(70, 40, 10, 10);
  labels(object).setTo(1);
  disparity(ring_inner).setTo(1.f / 2);  // the 3 px ring around it stays at the background's
  disparity(12, 20) = 1.f;  // depth 1, nearer than the slab
  known(20, 30) = 0;
  disparity(20, 30) = 1.f / 50;  // unknown: left as it is
  labels(second).setTo(2);
  disparity(second).setTo(1.f / 4);  // 10 px at depth 4: 0.4 wide, slab 3.8..4.2
  disparity(45, 75) = 1.f / 10;
  const Intrinsics k{100, 100, 50, 30};
  const cv::Mat1f out = BoundObjectDepths(disparity, labels, known, k);
  EXPECT_FLOAT_EQ(out(20, 20), 1.f / 2) << "the body stays";
  EXPECT_FLOAT_EQ(out(10, 10), 1.f / 2.4f) << "the ramp stops at the slab's back";
  EXPECT_FLOAT_EQ(out(29, 49), 1.f / 2.4f);
  EXPECT_FLOAT_EQ(out(12, 20), 1.f / 1.6f) << "and nearer pixels at its front";
  EXPECT_FLOAT_EQ(out(20, 30), 1.f / 50) << "unknown depth is not touched";
  EXPECT_FLOAT_EQ(out(0, 0), 1.f / 20) << "nor the background";
  EXPECT_FLOAT_EQ(out(35, 15), 1.f / 20);
  EXPECT_FLOAT_EQ(out(42, 72), 1.f / 4);
  EXPECT_FLOAT_EQ(out(45, 75), 1.f / 4.2f);
  // Without objects nothing changes; sizes must agree.
  EXPECT_EQ(cv::norm(BoundObjectDepths(disparity, cv::Mat1b(60, 100, uchar(0)), {}, k), disparity, cv::NORM_INF), 0.0);
  EXPECT_THROW(BoundObjectDepths(disparity, cv::Mat1b(10, 10, uchar(0)), {}, k), Error);
}

// An 80 x 48 px object at depth 2 (f = 100: slab 1.2..2.8) with a flat interior and a 4 px ring
// ramping to the background's depth 20: eroded by 48 / 8 = 6 px its interior is all at depth 2,
// so the ring stops there, not at the slab's back, and a nearer interior pixel still stops at
// the slab's front.
TEST(ObjectDepth, AnObjectsBorderIsNoFartherThanItsInterior) {
  cv::Mat1f disparity(80, 120, 1.f / 20);
  cv::Mat1b labels(80, 120, uchar(0));
  const cv::Rect object(20, 16, 80, 48);
  labels(object).setTo(1);
  for (int y = object.y; y < object.br().y; ++y)
    for (int x = object.x; x < object.br().x; ++x) {
      const int ring = std::min({x - object.x, object.br().x - 1 - x, y - object.y, object.br().y - 1 - y});
      if (ring < 4) disparity(y, x) = 1.f / (20 - 4.5f * (ring + 0.5f));  // depth 17.75 .. 4.25
      else disparity(y, x) = 1.f / 2;
    }
  disparity(30, 60) = 1.f;  // depth 1, nearer than the slab
  const Intrinsics k{100, 100, 60, 40};
  const cv::Mat1f out = BoundObjectDepths(disparity, labels, {}, k);
  EXPECT_FLOAT_EQ(out(16, 20), 1.f / 2) << "the ring stops at the interior's depth";
  EXPECT_FLOAT_EQ(out(40, 23), 1.f / 2);
  EXPECT_FLOAT_EQ(out(40, 60), 1.f / 2) << "the interior stays";
  EXPECT_FLOAT_EQ(out(30, 60), 1.f / 1.2f) << "a nearer pixel stops at the slab's front";
  EXPECT_FLOAT_EQ(out(5, 5), 1.f / 20) << "the background stays";
}

// Each border pixel takes its own nearest interior pixel's depth: an 80 x 48 px object (f = 100)
// whose interior is at depth 1.8 on the left half and 2.2 on the right, with a 4 px ring at the
// background's depth 20; a 4 px wide arm reaching 30 px out of its right side, too thin for an
// interior, ramps to depth 2.6 (within the slab) and keeps it beyond 2e = 12 px from the body;
// the object's left side lies on the image frame, where there is no blur to undo.
TEST(ObjectDepth, EachBorderPixelIsHeldToItsNearestInteriorPixelButThinPartsAndTheFrameAreNot) {
  cv::Mat1f disparity(80, 160, 1.f / 20);
  cv::Mat1b labels(80, 160, uchar(0));
  const cv::Rect object(0, 16, 80, 48), arm(80, 38, 30, 4);
  labels(object).setTo(1);
  labels(arm).setTo(1);
  for (int y = object.y; y < object.br().y; ++y)
    for (int x = object.x; x < object.br().x; ++x) {
      const int ring = std::min({object.br().x - 1 - x, y - object.y, object.br().y - 1 - y});
      disparity(y, x) = ring < 4 ? 1.f / 20 : (x < 40 ? 1.f / 1.8f : 1.f / 2.2f);
    }
  disparity(cv::Rect(0, 30, 4, 10)).setTo(1.f / 2.6f);  // on the frame, farther than the interior
  for (int x = arm.x; x < arm.br().x; ++x) disparity(cv::Rect(x, arm.y, 1, arm.height)).setTo(1.f / 2.6f);
  const Intrinsics k{100, 100, 80, 40};
  const cv::Mat1f out = BoundObjectDepths(disparity, labels, {}, k);
  EXPECT_FLOAT_EQ(out(16, 20), 1.f / 1.8f) << "the top ring over the left half takes the left's depth";
  EXPECT_FLOAT_EQ(out(63, 60), 1.f / 2.2f) << "and over the right half the right's";
  EXPECT_FLOAT_EQ(out(40, 79), 1.f / 2.2f);
  EXPECT_FLOAT_EQ(out(35, 2), 1.f / 2.6f) << "the frame is not a border";
  EXPECT_FLOAT_EQ(out(40, 105), 1.f / 2.6f) << "the arm's far end keeps its depth";
}

}  // namespace
}  // namespace fa
