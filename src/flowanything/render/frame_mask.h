#pragma once
// Which fill pixels of a rendered view show content that entered the frame, rather than
// background a nearer surface moved off (docs/realism.md): a fill pixel is out of frame when, at
// the farthest depth rendered near it (what most likely continues there), its source position
// lies outside the source image.
#include <opencv2/core.hpp>

#include "flowanything/render/renderer.h"

namespace fa {

// The farthest rendered depth around each pixel, grown into the fill pixels from the nearest
// rendered ones (on a 4x coarser grid, max-pooled). depth: 0 = not rendered. All 0 if nothing is.
cv::Mat1f FarthestNearbyDepth(const cv::Mat1f& depth);

// 1 at fill pixels whose source position, at FarthestNearbyDepth, is outside the source image or
// behind the source camera. fill: nonzero = filled; depth: rendered target depth, 0 in fill pixels.
cv::Mat1b OutOfFrameFill(const ViewPair& views, const cv::Mat1b& fill, const cv::Mat1f& depth, int source_width,
                         int source_height);

}  // namespace fa
