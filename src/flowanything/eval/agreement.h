#pragma once
// Label/image agreement: img2 sampled at x + F(x) should give back img1 wherever the source pixel
// is visible in the target. This is the property every generated sample is checked against.
#include <opencv2/core.hpp>

namespace fa {

// img2 resampled onto the source grid at x + F(x), bilinearly (cv::remap). 8-bit in, float out.
cv::Mat3f WarpToSource(const cv::Mat3b& img2, const cv::Mat2f& flow);

// PSNR (peak 255) of a against b over the pixels where mask != 0; +inf for identical.
double MaskedPsnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat1b& mask);

// PSNR of img1 against img2 at x + F(x) over valid, non-occluded pixels.
double AgreementPsnr(const cv::Mat3b& img1, const cv::Mat3b& img2, const cv::Mat2f& flow,
                     const cv::Mat1b& valid, const cv::Mat1b& occ);

}  // namespace fa
