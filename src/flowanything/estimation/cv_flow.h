#pragma once
// The OpenCV-plugin door of flow estimation: video files (videoio) and DeepFlow (optflow, contrib)
// live in libflowanything_cvcodecs.so with imgcodecs, which they link (GDAL and ~140 libraries),
// opened on first use. Users: flow_inputs.cc (--video) and flow_method.cc (deepflow).
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {

// The plugin's table: `extern "C" const CvFlowPluginApi* fa_cv_flow_api()`.
inline constexpr int kCvFlowPluginVersion = 1;
struct CvFlowPluginApi {
  int version = kCvFlowPluginVersion;
  // Every frame of a video as 8-bit BGR (at most max_frames); false with *error when it cannot be opened.
  bool (*read_video)(const std::string& path, std::vector<cv::Mat>* frames, size_t max_frames, std::string* error) = nullptr;
  // DeepFlow of two 8-bit grey images: CV_32FC2; false with *error.
  bool (*deepflow)(const cv::Mat& grey1, const cv::Mat& grey2, cv::Mat* flow, std::string* error) = nullptr;
};

// The table, or nullptr with *why set (one line).
const CvFlowPluginApi* CvFlowPlugin(std::string* why);

}  // namespace fa
