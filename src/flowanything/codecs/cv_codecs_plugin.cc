// libflowanything_cvcodecs.so: OpenCV's imgcodecs for the formats FlowAnything does not decode
// itself (io/image_codec.h). Kept out of the program so that GDAL and its hundred libraries load
// only when such a file is actually read.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/optflow.hpp>
#include <opencv2/videoio.hpp>
#include <opencv2/ximgproc/segmentation.hpp>

#include "flowanything/estimation/cv_flow.h"
#include "flowanything/io/image_codec.h"
#include "flowanything/scene/graph_segmentation.h"

namespace {

bool Decode(const std::vector<unsigned char>& bytes, cv::Mat* out, std::string* error) {
  try {
    *out = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    *error = e.err;
    out->release();
  }
  return !out->empty();
}

bool Encode(const std::string& ext, const cv::Mat& image, std::vector<unsigned char>* out, std::string* error) {
  try {
    if (cv::imencode(ext, image, *out)) return true;
    *error = "OpenCV cannot encode " + ext;
  } catch (const cv::Exception& e) {
    *error = e.err;
  }
  return false;
}

bool ReadVideo(const std::string& path, std::vector<cv::Mat>* frames, size_t max_frames, std::string* error) {
  try {
    cv::VideoCapture cap(path);
    if (!cap.isOpened()) {
      *error = "cannot open the video (OpenCV VideoCapture)";
      return false;
    }
    cv::Mat f;
    while (frames->size() < max_frames && cap.read(f)) {
      if (f.type() != CV_8UC3) {
        *error = "video frames are not 8-bit colour";
        return false;
      }
      frames->push_back(f.clone());
    }
    return true;
  } catch (const cv::Exception& e) {
    *error = e.err;
    return false;
  }
}

bool DeepFlow(const cv::Mat& grey1, const cv::Mat& grey2, cv::Mat* flow, std::string* error) {
  try {
    cv::optflow::createOptFlow_DeepFlow()->calc(grey1, grey2, *flow);
    return true;
  } catch (const cv::Exception& e) {
    *error = e.err;
    return false;
  }
}

bool GraphSegmentation(const cv::Mat& image, double sigma, float k, int min_size, cv::Mat* labels, std::string* error) {
  try {
    cv::ximgproc::segmentation::createGraphSegmentation(sigma, k, min_size)->processImage(image, *labels);
    return true;
  } catch (const cv::Exception& e) {
    *error = e.err;
    return false;
  }
}

}  // namespace

// The plugin's exports, one table per door; the only extern "C" here.
#define FA_PLUGIN_EXPORT extern "C" __attribute__((visibility("default")))

FA_PLUGIN_EXPORT const fa::CvCodecsPluginApi* fa_cvcodecs_plugin_api() {
  static const fa::CvCodecsPluginApi api = [] {
    fa::CvCodecsPluginApi a;
    a.decode = &Decode;
    a.encode = &Encode;
    return a;
  }();
  return &api;
}

FA_PLUGIN_EXPORT const fa::CvFlowPluginApi* fa_cv_flow_api() {
  static const fa::CvFlowPluginApi api = [] {
    fa::CvFlowPluginApi a;
    a.read_video = &ReadVideo;
    a.deepflow = &DeepFlow;
    return a;
  }();
  return &api;
}

FA_PLUGIN_EXPORT const fa::GraphSegmentationPluginApi* fa_cv_segmentation_api() {
  static const fa::GraphSegmentationPluginApi api = [] {
    fa::GraphSegmentationPluginApi a;
    a.graph_segmentation = &GraphSegmentation;
    return a;
  }();
  return &api;
}
