#pragma once
// The OpenCV-plugin door of object proposals: ximgproc's graph segmentation (Felzenszwalb) lives
// in libflowanything_cvcodecs.so with imgcodecs, opened on first use. User: object_proposals.cc.
#include <string>

#include <opencv2/core.hpp>

namespace fa {

// The plugin's table: `extern "C" const GraphSegmentationPluginApi* fa_cv_segmentation_api()`.
inline constexpr int kGraphSegmentationPluginVersion = 1;
struct GraphSegmentationPluginApi {
  int version = kGraphSegmentationPluginVersion;
  // Graph segmentation of a float image: CV_32S labels; false with *error.
  bool (*graph_segmentation)(const cv::Mat& image, double sigma, float k, int min_size, cv::Mat* labels,
                             std::string* error) = nullptr;
};

// The table, or nullptr with *why set (one line).
const GraphSegmentationPluginApi* GraphSegmentationPlugin(std::string* why);

}  // namespace fa
