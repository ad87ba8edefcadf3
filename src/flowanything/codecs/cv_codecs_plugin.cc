// libflowanything_cvcodecs.so: OpenCV's imgcodecs for the formats FlowAnything does not decode
// itself (io/image_codec.h). Kept out of the program so that GDAL and its hundred libraries load
// only when such a file is actually read.
#include <opencv2/imgcodecs.hpp>

#include "flowanything/io/image_codec.h"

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

}  // namespace

extern "C" __attribute__((visibility("default"))) const fa::CvCodecsPluginApi* fa_cvcodecs_plugin_api() {
  static const fa::CvCodecsPluginApi api = [] {
    fa::CvCodecsPluginApi a;
    a.decode = &Decode;
    a.encode = &Encode;
    return a;
  }();
  return &api;
}
