#include "flowanything/train/sample_files.h"

#include <cstring>

#include <opencv2/imgproc.hpp>

#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_codec.h"
#include "flowanything/io/image_io.h"
#include "flowanything/train/pnm.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/util/error.h"
#include "flowanything/util/path.h"

namespace fa::train {
namespace {

constexpr uint64_t kMaxFlowBytes = uint64_t{1} << 30;

std::string Extension(const FileRef& ref) { return LowerExtension(ref.offset >= 0 ? ref.member : ref.path); }

bool StartsWith(const std::vector<unsigned char>& b, const char* sig, size_t n) {
  return b.size() >= n && std::memcmp(b.data(), sig, n) == 0;
}

// The checks DecodeImageFile makes on a file, for bytes from a tar member: complete data, sane size.
cv::Mat DecodeImageBytes(const std::vector<unsigned char>& b, const std::string& what) {
  if (b.empty()) throw FileError(what, "empty file");
  if (StartsWith(b, "\x89PNG", 4) && (b.size() < 20 || std::memcmp(b.data() + b.size() - 8, "IEND", 4) != 0))
    throw FileError(what, "truncated PNG (no IEND chunk at the end)");
  if (StartsWith(b, "\xFF\xD8", 2)) {
    bool eoi = false;
    for (size_t i = b.size() - 2, n = 0; n < 4096 && i > 0 && !eoi; --i, ++n) eoi = b[i] == 0xFF && b[i + 1] == 0xD9;
    if (!eoi) throw FileError(what, "truncated JPEG (no end-of-image marker)");
  }
  ImageHeader header;
  if (PeekImageHeader(b.data(), b.size(), &header) && (header.width > kMaxImageSide || header.height > kMaxImageSide))
    throw FileError(what, "image too large (" + std::to_string(header.width) + "x" + std::to_string(header.height) + ")");
  return DecodeImage(b, what);
}

// 8-bit RGB from decoded pixels in `bgr_order` (OpenCV's decoders) or file order (PPM: RGB).
cv::Mat3b ToRgb8(cv::Mat img, bool bgr_order, const std::string& what) {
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
    case 3:
      if (bgr_order) cv::cvtColor(img, out, cv::COLOR_BGR2RGB);
      else out = img;
      break;
    case 4: cv::cvtColor(img, out, bgr_order ? cv::COLOR_BGRA2RGB : cv::COLOR_RGBA2RGB); break;
    default: throw FileError(what, "unsupported channel count " + std::to_string(img.channels()));
  }
  if (out.cols < 2 || out.rows < 2) throw FileError(what, "image too small (" + std::to_string(out.cols) + "x" + std::to_string(out.rows) + ")");
  return out;
}

cv::Mat DecodeAny(const FileRef& ref, bool* bgr_order) {
  const std::string what = ref.Describe();
  *bgr_order = true;
  if (ref.offset < 0 && Extension(ref) != ".ppm" && Extension(ref) != ".pgm") return DecodeImageFile(ref.path);
  const std::vector<unsigned char> b = ReadRefBytes(ref, kMaxImageFileBytes);
  if (IsPnm(b)) {
    *bgr_order = false;
    return DecodePnm(b, what);
  }
  return DecodeImageBytes(b, what);
}

cv::Mat2f DecodeFloBytes(const std::vector<unsigned char>& b, const std::string& what) {
  if (b.size() < 12) throw FileError(what, "truncated .flo (shorter than its 12-byte header)");
  float tag;
  int32_t w, h;
  std::memcpy(&tag, b.data(), 4);
  std::memcpy(&w, b.data() + 4, 4);
  std::memcpy(&h, b.data() + 8, 4);
  if (tag != 202021.25f) throw FileError(what, "not a .flo file (wrong tag, expected PIEH)");
  if (w <= 0 || h <= 0 || w > kMaxImageSide || h > kMaxImageSide) throw FileError(what, "absurd .flo dimensions");
  const size_t need = 12 + static_cast<size_t>(w) * h * 8;
  if (b.size() < need) throw FileError(what, "truncated .flo (" + std::to_string(b.size()) + " bytes, header says " + std::to_string(need) + ")");
  cv::Mat2f flow(h, w);
  std::memcpy(flow.data, b.data() + 12, need - 12);
  return flow;
}

FlowField KittiFromPng(const cv::Mat& png, const std::string& what) {
  if (png.type() != CV_16UC3) throw FileError(what, "not a KITTI flow PNG (need 16-bit, 3 channels)");
  FlowField f;
  f.flow.create(png.size());
  f.valid.create(png.size());
  for (int y = 0; y < png.rows; ++y)
    for (int x = 0; x < png.cols; ++x) {
      const cv::Vec3w p = png.at<cv::Vec3w>(y, x);  // B = valid, G = v, R = u
      f.flow(y, x) = cv::Vec2f((p[2] - 32768.0f) / 64.0f, (p[1] - 32768.0f) / 64.0f);
      f.valid(y, x) = p[0] > 0;
    }
  return f;
}

}  // namespace

std::string FileRef::Describe() const { return offset >= 0 ? path + ":" + member : path; }

std::vector<unsigned char> ReadRefBytes(const FileRef& ref, uint64_t max_bytes) {
  if (ref.offset < 0) return ReadFileBytes(ref.path, max_bytes);
  return ReadFileRange(ref.path, ref.offset, ref.size, max_bytes, ref.Describe());
}

cv::Mat3b LoadImageRgb(const FileRef& ref) {
  bool bgr = true;
  cv::Mat img = DecodeAny(ref, &bgr);
  return ToRgb8(img, bgr, ref.Describe());
}

FlowField LoadFlowRef(const FileRef& ref) {
  const std::string what = ref.Describe();
  const std::string ext = Extension(ref);
  if (ref.offset < 0) {
    if (ext == ".png") {  // KITTI; decoded with the truncation checks of DecodeImageFile
      return KittiFromPng(DecodeImageFile(ref.path), what);
    }
    return ReadFlowFile(ref.path);
  }
  FlowField f;
  if (ext == ".png") return KittiFromPng(DecodeImageBytes(ReadRefBytes(ref, kMaxImageFileBytes), what), what);
  if (ext == ".flo") f.flow = DecodeFloBytes(ReadRefBytes(ref, kMaxFlowBytes), what);
  else if (ext == ".npy") f.flow = DecodeNpyFlow(ReadRefBytes(ref, kMaxFlowBytes), what);
  else throw FileError(what, "flow members of a tar must be .flo, .png (KITTI) or .npy");
  f.valid = KnownFlowMask(f.flow);
  return f;
}

cv::Mat1b LoadMaskRef(const FileRef& ref) {
  bool bgr = true;
  const cv::Mat img = DecodeAny(ref, &bgr);
  std::vector<cv::Mat> channels;
  cv::split(img, channels);
  cv::Mat1b any(img.size(), uchar(0));
  for (const cv::Mat& c : channels) any.setTo(1, c != 0);
  return any;
}

}  // namespace fa::train
