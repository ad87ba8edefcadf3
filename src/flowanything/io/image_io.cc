#include "flowanything/io/image_io.h"

#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "flowanything/io/image_codec.h"

#include "flowanything/io/file.h"
#include "flowanything/util/error.h"
#include "flowanything/util/format.h"

namespace fa {
namespace {

bool StartsWith(const std::vector<unsigned char>& b, std::initializer_list<unsigned char> sig) {
  if (b.size() < sig.size()) return false;
  size_t i = 0;
  for (unsigned char c : sig)
    if (b[i++] != c) return false;
  return true;
}

void CheckComplete(const std::string& path, const std::vector<unsigned char>& b) {
  if (b.empty()) throw FileError(path, "empty file");
  if (StartsWith(b, {0x89, 'P', 'N', 'G'})) {
    // A complete PNG ends with the IEND chunk: 4 length bytes, "IEND", 4 CRC bytes.
    if (b.size() < 20 || std::string(b.end() - 8, b.end() - 4) != "IEND")
      throw FileError(path, "truncated PNG (no IEND chunk at the end)");
  } else if (StartsWith(b, {0xFF, 0xD8})) {
    // JPEG: the end-of-image marker must be present (some writers add a few trailing bytes).
    bool eoi = false;
    for (size_t i = b.size() >= 2 ? b.size() - 2 : 0, n = 0; n < 4096 && i > 0; --i, ++n)
      if (b[i] == 0xFF && b[i + 1] == 0xD9) { eoi = true; break; }
    if (!eoi) throw FileError(path, "truncated JPEG (no end-of-image marker)");
  }
}

}  // namespace

namespace {

// Refuses sizes over the side limit or over `max_megapixels` (0: none).
void CheckImageSize(const std::string& path, int64_t width, int64_t height, double max_megapixels) {
  const std::string size = std::to_string(width) + "x" + std::to_string(height);
  if (width > kMaxImageSide || height > kMaxImageSide)
    throw FileError(path, "image too large (" + size + "; at most " + std::to_string(kMaxImageSide) + " px per side)");
  const double mp = static_cast<double>(width) * static_cast<double>(height) / 1e6;
  if (max_megapixels > 0 && mp > max_megapixels) {
    char text[160];
    std::snprintf(text, sizeof text, "image too large (%s = %.1f megapixels; the limit is ", size.c_str(), mp);
    throw FileError(path, text + FieldRef("max_megapixels") + " " + FormatNumber(max_megapixels) + ")");
  }
}

}  // namespace

cv::Mat DecodeImageBytes(const std::vector<unsigned char>& bytes, const std::string& what, double max_megapixels) {
  CheckComplete(what, bytes);
  ImageHeader header;
  // From the header, before any pixel memory is allocated.
  if (PeekImageHeader(bytes.data(), bytes.size(), &header)) CheckImageSize(what, header.width, header.height, max_megapixels);
  cv::Mat img = DecodeImage(bytes, what);
  CheckImageSize(what, img.cols, img.rows, max_megapixels);
  if (img.cols < 2 || img.rows < 2) throw FileError(what, "image too small (" + std::to_string(img.cols) + "x" + std::to_string(img.rows) + ")");
  return img;
}

cv::Mat DecodeImageFile(const std::string& path, std::vector<unsigned char>* keep, double max_megapixels) {
  std::vector<unsigned char> bytes = ReadFileBytes(path, kMaxImageFileBytes);
  cv::Mat img = DecodeImageBytes(bytes, path, max_megapixels);
  if (keep) *keep = std::move(bytes);
  return img;
}

cv::Mat3b PhotoFromDecoded(cv::Mat img, const std::string& what, std::string* conversions) {
  std::string done;
  if (img.depth() == CV_16U) {
    img.convertTo(img, CV_8U, 1.0 / 257.0);
    done += "16-bit reduced to 8-bit; ";
  } else if (img.depth() != CV_8U) {
    throw FileError(what, "unsupported pixel type (expected 8- or 16-bit integer channels)");
  }
  cv::Mat3b out;
  switch (img.channels()) {
    case 1: cv::cvtColor(img, out, cv::COLOR_GRAY2BGR); done += "grey replicated to 3 channels; "; break;
    case 3: out = img; break;
    case 4: cv::cvtColor(img, out, cv::COLOR_BGRA2BGR); done += "alpha channel dropped; "; break;
    default: throw FileError(what, "unsupported channel count " + std::to_string(img.channels()));
  }
  if (conversions) *conversions = done.empty() ? "" : done.substr(0, done.size() - 2);
  return out;
}

cv::Mat3b ReadPhoto(const std::string& path, std::string* note, std::vector<unsigned char>* png, double max_megapixels) {
  std::vector<unsigned char> bytes;
  std::string conversions;
  const cv::Mat3b out = PhotoFromDecoded(DecodeImageFile(path, png ? &bytes : nullptr, max_megapixels), path, &conversions);
  if (note && !conversions.empty()) *note = path + ": " + conversions;
  if (png) {
    png->clear();
    if (conversions.empty() && StartsWith(bytes, {0x89, 'P', 'N', 'G'})) *png = std::move(bytes);
  }
  return out;
}

std::vector<unsigned char> EncodePng(const cv::Mat& image) { return EncodePngBytes(image, PngContent::kPhoto); }
std::vector<unsigned char> EncodeMaskPng(const cv::Mat& mask) { return EncodePngBytes(mask, PngContent::kMask); }

void WritePng(const std::string& path, const cv::Mat& image) {
  std::vector<unsigned char> buf;
  try {
    buf = EncodePng(image);
  } catch (const Error&) {
    throw FileError(path, "PNG encoding failed");
  }
  WriteFileBytes(path, buf);
}

}  // namespace fa
