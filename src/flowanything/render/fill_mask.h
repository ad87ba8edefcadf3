#pragma once
// The fill mask (hole.png, docs/method.md "The fill mask"): every pixel of a rendered view whose
// colour is not a faithful render of content img1 shows. A pixel is faithful when it is covered,
// its content maps back inside the source frame onto the surface the source shows there, and the
// mapping does not magnify it by more than a bound. Everything else is filled and marked.
#include <vector>

#include <opencv2/core.hpp>

#include "flowanything/geometry/intrinsics.h"
#include "flowanything/geometry/rigid3.h"
#include "flowanything/render/renderer.h"

namespace fa {

struct FillMaskOptions {
  float min_coverage = 0.5f;        // rendered coverage below this: uncovered
  double max_magnification = 2.0;   // stretched: one source pixel spread over more than this many target px in some direction
  double hidden_tolerance = 0;      // disparity: the rendered point lies behind the source surface at its source position by more than this: hidden
  bool grow_thin = true;            // marked parts a 3x3 opening removes (at most 2 px wide) grow by one pixel around them
  void Check() const;               // throws fa::Error on a bad value
};

// Why a pixel is filled; 0 = faithful. The first that applies, in this order.
enum class FillReason : uint8_t {
  kFaithful = 0,
  kUncovered = 1,   // coverage < min_coverage (nothing, or too little, lands there)
  kOutOfFrame = 2,  // its content maps outside the source image (entered the frame)
  kHidden = 3,      // its content maps behind the surface the source shows there (revealed)
  kStretched = 4,   // the mapping magnifies it by more than max_magnification (across depth edges)
  kGrown = 5,       // next to a thin marked part (grow_thin)
};

// What the mask is computed from. The target view's depth is the rendered target-camera depth of
// the content each target pixel shows (renderer.h); `front` names the
// segment whose content dominates each pixel (CompositeByDepth), and `motions[k]` moves segment k
// from the source camera into the target camera (X_t = R X_s + t).
struct FillMaskInput {
  const TargetView& view;
  const cv::Mat1b& front;                // segment index per target pixel; may be empty (all 0)
  const std::vector<Rigid3>& motions;    // per segment
  const Intrinsics& source, & target;
  const cv::Mat1f& source_disparity;     // 1 / source depth, the source image's size
};

// The reason per target pixel (FillReason values).
cv::Mat1b FillReasons(const FillMaskInput& in, const FillMaskOptions& options);
// 1 at pixels whose mapping into the source magnifies them by more than max_magnification in some
// direction: 1 / (the smaller singular value of the Jacobian of target -> source positions), from
// the neighbours with a position (not NaN) and the same group (central differences, one-sided at
// an end; no test without a neighbour in x or in y). groups may be empty (all one group).
cv::Mat1b StretchedPixels(const cv::Mat2f& source_positions, const cv::Mat1b& groups, double max_magnification);
// 1 where FillReasons is not kFaithful.
cv::Mat1b FillMask(const cv::Mat1b& reasons);

}  // namespace fa
