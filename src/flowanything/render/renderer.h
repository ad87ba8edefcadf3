#pragma once
// Volume rendering of an MPI (DESIGN.md section 4): the target view by front-to-back compositing
// of homography-warped planes, and the forward flow on the source grid from the source view.
#include <opencv2/core.hpp>

#include "flowanything/geometry/intrinsics.h"
#include "flowanything/geometry/rigid3.h"
#include "flowanything/mpi/mpi.h"

namespace fa {

// The camera pair a rendering is made for: source intrinsics, target intrinsics (usually the same)
// and size, and the motion X_t = R X_s + t.
struct ViewPair {
  Intrinsics source;
  Intrinsics target;
  int target_width = 0, target_height = 0;
  Rigid3 motion;

  static ViewPair Same(const Intrinsics& k, int width, int height, const Rigid3& motion) {
    return {k, k, width, height, motion};
  }
  // H_n = K_t (R + t [0 0 1] / d) K_s^-1: source pixel to target pixel for the plane at depth d.
  cv::Matx33d PlaneHomography(double depth) const;
};

// The composited target view. colour is premultiplied (sum of w_n C_n); depth is normalised
// (sum w_n z_n / coverage), 0 where coverage is 0.
struct TargetView {
  cv::Mat3f colour;
  cv::Mat1f coverage;
  cv::Mat1f depth;
};

// The source-view composite: forward flow, the expected target-camera depth of each source point,
// and the source coverage (1 for the built-in MPI). valid: flow defined (covered, in front of the
// target camera).
struct SourceView {
  cv::Mat2f flow;
  cv::Mat1f target_depth;
  cv::Mat1f coverage;
  cv::Mat1b valid;
};

TargetView RenderTarget(const Mpi& mpi, const ViewPair& views);
SourceView RenderSource(const Mpi& mpi, const ViewPair& views);

// Straight colour from a target view: colour / coverage where coverage > 0, else black.
cv::Mat3b TargetImage(const TargetView& view);

// occ(x) = 1 where x + F(x) leaves the target frame or where the target view there is nearer than
// the point itself: 1/D_t > 1/z_own + tolerance, the tolerance in disparity (see docs/method.md).
// fill (optional, nonzero = filled; the fill mask): filled target pixels count as holes, since what
// img2 shows there is not the point.
cv::Mat1b OcclusionMask(const SourceView& source, const TargetView& target, double disparity_tolerance,
                        const cv::Mat1b& fill = cv::Mat1b());

}  // namespace fa
