#pragma once
// The default filler for everything the photo does not show (docs/realism.md). Two layers:
//  1. disocclusions (fill pixels inside the frame): background that a nearer surface moved off, so
//     they are filled by OpenCV Telea from the far side of their border only (FarSideSources);
//  2. out-of-frame pixels (content that entered the frame): OpenCV Navier-Stokes next to the
//     rendered pixels, cross-faded into a smooth multi-scale (Gaussian pull-push) fill further out,
//     so that large regions are neither streaky (Telea / NS alone) nor blocky (box pull-push).
// Disocclusions are likewise cross-faded from Telea into a smoothed copy of itself a few px in.
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "flowanything/inpaint/inpainter.h"

namespace fa {

struct LayeredFillOptions {
  // Defaults chosen on the Middlebury motorcycle pair (docs/realism.md).
  double telea_radius = 5.0;        // OpenCV Telea / NS neighbourhood radius for disocclusions, px
  double outside_radius = 8.0;      // the same for out-of-frame pixels, px
  bool outside_half_res = true;     // out-of-frame fill at half resolution (radius / 2) but for a 3 px band
  double blend_begin = 32.0;        // out-of-frame pixels nearer than this to a rendered pixel: OpenCV's fill only (px)
  double blend_end = 128.0;         // farther than this: the smooth fill only (px); linear in between
  double inside_blend_begin = 2.0;  // disocclusions: OpenCV's fill cross-faded from this distance to their
  double inside_blend_end = 12.0;   // far-side sources (px) to this one into its own Gaussian-smoothed
  double inside_sigma = 8.0;        // version (sigma px, over disocclusion pixels only); end 0 = off
  bool inside_ns = false;           // disocclusions by OpenCV Navier-Stokes instead of Telea
  bool outside_ns = true;           // out-of-frame pixels by OpenCV Navier-Stokes instead of Telea
  int side_radius = 24;             // near/far side of a disocclusion judged over border pixels this close, px
  void Check() const;         // throws fa::Error on a bad value
  // "layered" or "layered:KEY=V,..." with KEY in r (telea_radius), or (outside_radius), ohr (0/1), b0, b1, ib0, ib1, is (inside_sigma), ins, ons (0/1), sr (side_radius).
  static LayeredFillOptions Parse(const std::string& spec);
};

std::unique_ptr<Inpainter> MakeLayeredInpainter(const LayeredFillOptions& options, const std::string& name = "layered");

// Normalised-convolution pyramid fill: known pixels stay, every other pixel gets a smooth blend
// of the known ones, coarse to fine with OpenCV's 5x5 Gaussian pyramid (no block artefacts).
cv::Mat3b SmoothPyramidFill(const cv::Mat3b& image, const cv::Mat1b& known);

// The pixels a disocclusion may take colour from, judged locally: a rendered pixel within
// `radius` px of the fill is excluded when the fill's border within `radius` px of it spans a depth
// step (far/near > 1.1) and the pixel is nearer than that border's midpoint (in disparity).
// Unlike FarSideSources this does not depend on how fill regions happen to connect.
cv::Mat1b LocalFarSideSources(const cv::Mat1b& fill, const cv::Mat1f& depth, int radius);

// The layered fill itself (see above); outside may be empty (then every fill pixel is treated as
// a disocclusion). Only fill pixels change.
cv::Mat3b LayeredFill(const FillInput& in, const LayeredFillOptions& options);

}  // namespace fa
