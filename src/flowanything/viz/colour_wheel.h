#pragma once
// Flow visualisation with the Middlebury colour wheel (Baker et al. 2011): hue is direction,
// saturation is magnitude over a normaliser; unknown pixels black.
#include <opencv2/core.hpp>

namespace fa {

// max_flow <= 0: normalise by the largest magnitude among known pixels. Returns 8-bit BGR.
cv::Mat3b FlowToColour(const cv::Mat2f& flow, double max_flow = 0, const cv::Mat1b& known = cv::Mat1b());

// One picture of a sample: img1 | img2 on top, flow colour | valid, occ, hole masks below.
cv::Mat3b SampleSheet(const cv::Mat3b& img1, const cv::Mat3b& img2, const cv::Mat2f& flow, const cv::Mat1b& valid,
                      const cv::Mat1b& occ, const cv::Mat1b& hole);

}  // namespace fa
