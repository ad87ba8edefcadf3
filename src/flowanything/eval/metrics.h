#pragma once
// Optical-flow benchmark metrics exactly as DESIGN.md section 8 defines them.
//
// Per pixel: epe = ||F_pred - F_gt||_2.
//   Fl (KITTI outlier): epe > 3 px and epe / ||F_gt|| > 0.05 (written epe > 0.05 ||F_gt|| so that
//                       ||F_gt|| = 0 needs no division).
//   1px / 3px / 5px:    epe >= 1, >= 3, >= 5 (SEA-RAFT's "1px" convention).
// Fl-all and the px rates are percentages.
//
// Two averaging conventions, both always reported:
//   pooled     sums over every evaluated pixel of the whole set, divided by the set's pixel count
//              (the KITTI devkit's Fl-all).
//   per_image  each image's mean over its own pixels, then the plain mean over images (RAFT's KITTI
//              EPE, SEA-RAFT's Sintel / Spring figures). Images with no evaluated pixel are left
//              out of it.
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {

// Sums for one image over one region.
struct FlowCounts {
  long pixels = 0;
  double epe_sum = 0;
  long outliers = 0;  // KITTI Fl
  long over1 = 0, over3 = 0, over5 = 0;

  void Add(const FlowCounts& o);
};

// One pixel's error.
inline double EndPointError(const cv::Vec2f& pred, const cv::Vec2f& gt) {
  const double du = static_cast<double>(pred[0]) - gt[0], dv = static_cast<double>(pred[1]) - gt[1];
  return std::sqrt(du * du + dv * dv);
}
inline bool IsKittiOutlier(double epe, const cv::Vec2f& gt) {
  return epe > 3.0 && epe > 0.05 * std::hypot(static_cast<double>(gt[0]), static_cast<double>(gt[1]));
}

// Counts over the pixels where mask != 0 (sizes must agree; the caller checks and names files).
FlowCounts CountFlowErrors(const cv::Mat2f& pred, const cv::Mat2f& gt, const cv::Mat1b& mask);

// Means of one image (NaN when it has no pixel).
struct ImageMetrics {
  long pixels = 0;
  double epe = 0, fl_all = 0, px1 = 0, px3 = 0, px5 = 0;
};
ImageMetrics MeansOf(const FlowCounts& c);

struct Averaged {
  double pooled = 0;
  double per_image = 0;
};

// A set of images, both conventions.
struct SetMetrics {
  long pixels = 0;
  int images = 0;         // images given
  int images_counted = 0;  // images with at least one pixel (the per-image mean's denominator)
  Averaged epe, fl_all, px1, px3, px5;
};
SetMetrics Summarise(const std::vector<FlowCounts>& per_image);

}  // namespace fa
