#pragma once
// The forward-warping baseline (Depthstillation's approach): every source pixel is splatted to
// the nearest target pixel with a z-buffer, and the gaps are inpainted with OpenCV Telea. Kept
// as the reference the MPI renderer is measured against (see render/realism_test.cc).
#include <opencv2/core.hpp>

#include "flowanything/render/renderer.h"

namespace fa {

struct SplatResult {
  cv::Mat3b image;  // after inpainting
  cv::Mat1b hit;    // target pixels some source pixel landed on
};

// depth: metric z per source pixel (> 0).
SplatResult ForwardSplat(const cv::Mat3b& image, const cv::Mat1f& depth, const ViewPair& views);

}  // namespace fa
