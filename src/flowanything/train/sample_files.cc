#include "flowanything/train/sample_files.h"

#include <opencv2/imgproc.hpp>

#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/util/error.h"
#include "flowanything/util/path.h"

namespace fa::train {
namespace {

constexpr uint64_t kMaxFlowBytes = uint64_t{1} << 30;

std::string Extension(const FileRef& ref) { return LowerExtension(ref.offset >= 0 ? ref.member : ref.path); }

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

// A file (io/image_io.h DecodeImageFile) or a tar member, with the same checks.
cv::Mat DecodeAny(const FileRef& ref) {
  if (ref.offset < 0) return DecodeImageFile(ref.path);
  return DecodeImageBytes(ReadRefBytes(ref, kMaxImageFileBytes), ref.Describe());
}

}  // namespace

std::string FileRef::Describe() const { return offset >= 0 ? path + ":" + member : path; }

std::vector<unsigned char> ReadRefBytes(const FileRef& ref, uint64_t max_bytes) {
  if (ref.offset < 0) return ReadFileBytes(ref.path, max_bytes);
  return ReadFileRange(ref.path, ref.offset, ref.size, max_bytes, ref.Describe());
}

cv::Mat3b LoadImageRgb(const FileRef& ref) { return ToRgb8(DecodeAny(ref), ref.Describe()); }

FlowField LoadFlowRef(const FileRef& ref) {
  if (ref.offset < 0) return ReadFlowFile(ref.path);
  const std::string what = ref.Describe();
  const std::string ext = Extension(ref);
  if (ext == ".png") return DecodeKittiFlow(ReadRefBytes(ref, kMaxImageFileBytes), what);
  FlowField f;
  if (ext == ".flo") f.flow = DecodeFlo(ReadRefBytes(ref, kMaxFlowBytes), what);
  else if (ext == ".npy") f.flow = DecodeNpyFlow(ReadRefBytes(ref, kMaxFlowBytes), what);
  else throw FileError(what, "flow members of a tar must be .flo, .png (KITTI) or .npy");
  f.valid = KnownFlowMask(f.flow);
  return f;
}

cv::Mat1b LoadMaskRef(const FileRef& ref) {
  const cv::Mat img = DecodeAny(ref);
  std::vector<cv::Mat> channels;
  cv::split(img, channels);
  cv::Mat1b any(img.size(), uchar(0));
  for (const cv::Mat& c : channels) any.setTo(1, c != 0);
  return any;
}

}  // namespace fa::train
