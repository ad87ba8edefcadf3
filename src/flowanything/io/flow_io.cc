#include "flowanything/io/flow_io.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <sstream>


#include "flowanything/io/file.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/image_io.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

template <typename T>
void Append(std::vector<unsigned char>& out, const T& v) {
  const auto* p = reinterpret_cast<const unsigned char*>(&v);
  out.insert(out.end(), p, p + sizeof(T));
}

void CheckFlowAndMask(const cv::Mat2f& flow, const cv::Mat1b& valid) {
  if (flow.empty()) throw Error("flow writer: empty flow field");
  if (!valid.empty() && valid.size() != flow.size()) throw Error("flow writer: mask size differs from flow size");
}

}  // namespace

std::vector<unsigned char> EncodeFlo(const cv::Mat2f& flow, const cv::Mat1b& valid) {
  CheckFlowAndMask(flow, valid);
  std::vector<unsigned char> out;
  out.reserve(12 + flow.total() * 8);
  Append(out, kFloTag);
  Append(out, static_cast<int32_t>(flow.cols));
  Append(out, static_cast<int32_t>(flow.rows));
  out.resize(12 + flow.total() * 8);
  std::vector<float> row(2 * static_cast<size_t>(flow.cols));
  for (int y = 0; y < flow.rows; ++y) {
    const cv::Vec2f* f = flow[y];
    const uint8_t* v = valid.empty() ? nullptr : valid[y];
    for (int x = 0; x < flow.cols; ++x) {
      const bool ok = !v || v[x];
      row[2 * x] = ok ? f[x][0] : kUnknownFlow;
      row[2 * x + 1] = ok ? f[x][1] : kUnknownFlow;
    }
    std::memcpy(out.data() + 12 + size_t(y) * flow.cols * 8, row.data(), row.size() * sizeof(float));
  }
  return out;
}

void WriteFlo(const std::string& path, const cv::Mat2f& flow, const cv::Mat1b& valid) {
  WriteFileBytes(path, EncodeFlo(flow, valid));
}

cv::Mat2f ReadFlo(const std::string& path) { return DecodeFlo(ReadFileBytes(path), path); }

cv::Mat1b KnownFlowMask(const cv::Mat2f& flow) {
  cv::Mat1b m(flow.size());
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x) {
      const cv::Vec2f f = flow(y, x);
      m(y, x) = std::isfinite(f[0]) && std::isfinite(f[1]) && std::abs(f[0]) <= 1e9f && std::abs(f[1]) <= 1e9f;
    }
  return m;
}

std::vector<unsigned char> EncodeKittiFlow(const cv::Mat2f& flow, const cv::Mat1b& valid) {
  CheckFlowAndMask(flow, valid);
  cv::Mat_<cv::Vec3w> png(flow.size());
  auto q = [](float u) {
    const double v = std::round(static_cast<double>(u) * 64.0 + 32768.0);
    return static_cast<uint16_t>(std::clamp(v, 0.0, 65535.0));
  };
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x) {
      const bool ok = valid.empty() || valid(y, x);
      const cv::Vec2f f = flow(y, x);
      // OpenCV writes BGR: B slot = valid, G = v, R = u.
      png(y, x) = ok ? cv::Vec3w(1, q(f[1]), q(f[0])) : cv::Vec3w(0, 32768, 32768);
    }
  return EncodePng(png);
}

void WriteKittiFlow(const std::string& path, const cv::Mat2f& flow, const cv::Mat1b& valid) {
  WriteFileBytes(path, EncodeKittiFlow(flow, valid));
}

void ReadKittiFlow(const std::string& path, cv::Mat2f* flow, cv::Mat1b* valid) {
  FlowField f = DecodeKittiFlow(ReadFileBytes(path, kMaxImageFileBytes), path);
  *flow = f.flow;
  *valid = f.valid;
}

std::vector<unsigned char> EncodePfm(const cv::Mat& image) {
  if (image.type() != CV_32FC1 && image.type() != CV_32FC3) throw Error("PFM writer: need float, 1 or 3 channels");
  const int c = image.channels();
  std::ostringstream header;
  header << (c == 3 ? "PF" : "Pf") << "\n" << image.cols << " " << image.rows << "\n-1\n";
  const std::string h = header.str();
  std::vector<unsigned char> out(h.begin(), h.end());
  const size_t row_bytes = static_cast<size_t>(image.cols) * c * 4;
  out.reserve(out.size() + row_bytes * image.rows);
  for (int y = image.rows - 1; y >= 0; --y) {
    const unsigned char* p = image.ptr<unsigned char>(y);
    if (c == 3) {
      // PFM stores RGB; OpenCV holds BGR.
      const float* f = image.ptr<float>(y);
      for (int x = 0; x < image.cols; ++x)
        for (int k = 2; k >= 0; --k) Append(out, f[x * 3 + k]);
    } else {
      out.insert(out.end(), p, p + row_bytes);
    }
  }
  return out;
}

void WritePfm(const std::string& path, const cv::Mat& image) { WriteFileBytes(path, EncodePfm(image)); }

cv::Mat ReadPfm(const std::string& path) {
  const std::vector<unsigned char> b = ReadFileBytes(path);
  // Header: three whitespace-separated tokens after the magic; one whitespace byte before data.
  size_t pos = 0;
  auto token = [&]() {
    while (pos < b.size() && std::isspace(b[pos])) ++pos;
    const size_t start = pos;
    while (pos < b.size() && !std::isspace(b[pos])) ++pos;
    if (pos >= b.size()) throw FileError(path, "truncated PFM header");
    return std::string(b.begin() + start, b.begin() + pos);
  };
  const std::string magic = token();
  if (magic != "PF" && magic != "Pf") throw FileError(path, "not a PFM file (magic '" + magic.substr(0, 8) + "')");
  int w = 0, h = 0;
  double scale = 0;
  try {
    w = std::stoi(token());
    h = std::stoi(token());
    scale = std::stod(token());
  } catch (const std::logic_error&) {
    throw FileError(path, "malformed PFM header");
  }
  ++pos;  // the single whitespace byte that ends the header
  if (w <= 0 || h <= 0 || w > 100000 || h > 100000 || static_cast<int64_t>(w) * h > (int64_t{1} << 28))
    throw FileError(path, "absurd PFM dimensions");
  if (scale == 0) throw FileError(path, "PFM scale is zero");
  const int c = magic == "PF" ? 3 : 1;
  const size_t row_bytes = static_cast<size_t>(w) * c * 4;
  if (b.size() < pos + row_bytes * h) throw FileError(path, "truncated PFM data");
  const bool big_endian = scale > 0;
  cv::Mat out(h, w, c == 3 ? CV_32FC3 : CV_32FC1);
  for (int y = 0; y < h; ++y) {
    const unsigned char* src = b.data() + pos + row_bytes * (h - 1 - y);
    float* dst = out.ptr<float>(y);
    for (int x = 0; x < w * c; ++x) {
      unsigned char q[4];
      std::memcpy(q, src + 4 * x, 4);
      if (big_endian) std::swap(q[0], q[3]), std::swap(q[1], q[2]);
      float v;
      std::memcpy(&v, q, 4);
      // RGB on disk, BGR in memory.
      const int k = c == 3 ? (x / 3) * 3 + (2 - x % 3) : x;
      dst[k] = v;
    }
  }
  return out;
}

void WriteMaskPng(const std::string& path, const cv::Mat1b& mask) {
  cv::Mat1b vis = mask * 255;
  WritePng(path, vis);
}

}  // namespace fa
