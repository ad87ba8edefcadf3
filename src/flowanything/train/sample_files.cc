#include "flowanything/train/sample_files.h"

#include <opencv2/imgproc.hpp>

#include "flowanything/util/error.h"

namespace fa::train {
namespace {

// 8-bit RGB from decoded pixels in OpenCV's order (io/image_codec.h: BGR(A), grey).
cv::Mat3b ToRgb8(cv::Mat img, const std::string& what) {
  if (img.depth() == CV_16U) {
    img.convertTo(img, CV_8U, 1.0 / 257.0);
  } else if (img.depth() != CV_8U) {
    throw FileError(what, "unsupported pixel type (expected 8- or 16-bit integer channels)");
  }
  cv::Mat3b out;
  switch (img.channels()) {
    case 1: cv::cvtColor(img, out, cv::COLOR_GRAY2RGB); break;
    case 2: {  // grey + alpha
      cv::Mat grey;
      cv::extractChannel(img, grey, 0);
      cv::cvtColor(grey, out, cv::COLOR_GRAY2RGB);
      break;
    }
    case 3: cv::cvtColor(img, out, cv::COLOR_BGR2RGB); break;
    case 4: cv::cvtColor(img, out, cv::COLOR_BGRA2RGB); break;
    default: throw FileError(what, "unsupported channel count " + std::to_string(img.channels()));
  }
  if (out.cols < 2 || out.rows < 2) throw FileError(what, "image too small (" + std::to_string(out.cols) + "x" + std::to_string(out.rows) + ")");
  return out;
}

}  // namespace

cv::Mat3b LoadImageRgb(const FileRef& ref) { return ToRgb8(DecodeImageRef(ref), ref.Describe()); }

}  // namespace fa::train
