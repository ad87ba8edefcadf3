#include "flowanything/io/flow_formats.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <mutex>



#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/util/error.h"
#include "flowanything/util/path.h"
#include "flowanything/util/plugin.h"

namespace fa {
namespace {

// The same bound as the .flo and PFM readers: refuse before allocating.
bool AbsurdSize(int64_t w, int64_t h) {
  return w <= 0 || h <= 0 || w > 100000 || h > 100000 || w * h > (int64_t{1} << 28);
}

void CheckMask(const cv::Mat2f& flow, const cv::Mat1b& valid, const char* who) {
  if (flow.empty()) throw Error(std::string(who) + ": empty flow field");
  if (!valid.empty() && valid.size() != flow.size()) throw Error(std::string(who) + ": mask size differs from flow size");
}

float Unknown(const cv::Mat1b& valid, int y, int x, float v) {
  return valid.empty() || valid(y, x) ? v : std::numeric_limits<float>::quiet_NaN();
}

}  // namespace

FlowFileFormat FlowFormatOf(const std::string& path) {
  const std::string e = LowerExtension(path);
  if (e == ".flo") return FlowFileFormat::kFlo;
  if (e == ".png") return FlowFileFormat::kKittiPng;
  if (e == ".pfm") return FlowFileFormat::kPfm;
  if (e == ".npy") return FlowFileFormat::kNpy;
  if (e == ".flo5") return FlowFileFormat::kFlo5;
  throw FileError(path, "unknown flow file extension '" + e + "' (expected .flo, .png, .pfm, .npy or .flo5)");
}

bool IsFlowFileName(const std::string& path) {
  const std::string e = LowerExtension(path);
  return e == ".flo" || e == ".png" || e == ".pfm" || e == ".npy" || e == ".flo5";
}

FlowField ReadFlowFile(const std::string& path) {
  FlowField f;
  switch (FlowFormatOf(path)) {
    case FlowFileFormat::kKittiPng:
      ReadKittiFlow(path, &f.flow, &f.valid);
      return f;
    case FlowFileFormat::kFlo: f.flow = ReadFlo(path); break;
    case FlowFileFormat::kPfm: f.flow = ReadPfmFlow(path); break;
    case FlowFileFormat::kNpy: f.flow = ReadNpyFlow(path); break;
    case FlowFileFormat::kFlo5: f.flow = ReadFlo5(path); break;
  }
  f.valid = KnownFlowMask(f.flow);
  return f;
}

void WriteFlowFile(const std::string& path, const cv::Mat2f& flow, const cv::Mat1b& valid) {
  WriteFlowFile(path, FlowFormatOf(path), flow, valid);
}

void WriteFlowFile(const std::string& path, FlowFileFormat format, const cv::Mat2f& flow, const cv::Mat1b& valid) {
  switch (format) {
    case FlowFileFormat::kFlo: WriteFileBytes(path, EncodeFlo(flow, valid)); return;
    case FlowFileFormat::kKittiPng:
      WriteFileBytes(path, EncodeKittiFlow(flow, valid.empty() ? cv::Mat1b(flow.size(), uchar(1)) : valid));
      return;
    case FlowFileFormat::kPfm: WriteFileBytes(path, EncodePfmFlow(flow, valid)); return;
    case FlowFileFormat::kNpy: WriteFileBytes(path, EncodeNpyFlow(flow, valid)); return;
    case FlowFileFormat::kFlo5: WriteFlo5(path, flow, valid); return;
  }
}

cv::Mat2f DecodeFlo(const std::vector<unsigned char>& b, const std::string& what) {
  if (b.size() < 12) throw FileError(what, "truncated .flo (shorter than its 12-byte header)");
  float tag;
  int32_t w, h;
  std::memcpy(&tag, b.data(), 4);
  std::memcpy(&w, b.data() + 4, 4);
  std::memcpy(&h, b.data() + 8, 4);
  if (tag != kFloTag) throw FileError(what, "not a .flo file (wrong tag, expected PIEH)");
  if (AbsurdSize(w, h)) throw FileError(what, "absurd .flo dimensions " + std::to_string(w) + "x" + std::to_string(h));
  const size_t need = 12 + static_cast<size_t>(w) * h * 8;
  if (b.size() < need)
    throw FileError(what, "truncated .flo (" + std::to_string(b.size()) + " bytes, header says " + std::to_string(need) + ")");
  cv::Mat2f flow(h, w);
  std::memcpy(flow.data, b.data() + 12, need - 12);
  return flow;
}

FlowField DecodeKittiFlow(const std::vector<unsigned char>& bytes, const std::string& what) {
  const cv::Mat png = DecodeImageBytes(bytes, what);
  if (png.type() != CV_16UC3) throw FileError(what, "not a KITTI flow PNG (need 16-bit, 3 channels)");
  FlowField f;
  f.flow.create(png.size());
  f.valid.create(png.size());
  for (int y = 0; y < png.rows; ++y)
    for (int x = 0; x < png.cols; ++x) {
      const cv::Vec3w p = png.at<cv::Vec3w>(y, x);  // OpenCV's BGR: B = valid, G = v, R = u
      f.flow(y, x) = cv::Vec2f((p[2] - 32768.0f) / 64.0f, (p[1] - 32768.0f) / 64.0f);
      f.valid(y, x) = p[0] > 0;
    }
  return f;
}

cv::Mat1b ReadMaskFile(const std::string& path) { return MaskFromDecoded(DecodeImageFile(path)); }

cv::Mat1b MaskFromDecoded(const cv::Mat& img) {
  std::vector<cv::Mat> channels;
  cv::split(img, channels);
  cv::Mat1b any(img.size(), uchar(0));
  for (const cv::Mat& c : channels) any.setTo(1, c != 0);
  return any;
}

// ---------------------------------------------------------------------------------------------
// NumPy .npy: "\x93NUMPY", major, minor, header length (uint16 for 1.x, uint32 for 2.x / 3.x),
// then a Python dict literal {'descr': '<f4', 'fortran_order': False, 'shape': (H, W, 2), }.

std::vector<unsigned char> EncodeNpyFlow(const cv::Mat2f& flow, const cv::Mat1b& valid) {
  CheckMask(flow, valid, ".npy writer");
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + std::to_string(flow.rows) + ", " +
                       std::to_string(flow.cols) + ", 2), }";
  // Pad with spaces so that magic + version + length + header (ending in '\n') is a multiple of 64.
  const size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header.push_back('\n');
  std::vector<unsigned char> out = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
  out.reserve(10 + header.size() + flow.total() * 8);
  const uint16_t len = static_cast<uint16_t>(header.size());
  out.push_back(static_cast<unsigned char>(len & 0xff));
  out.push_back(static_cast<unsigned char>(len >> 8));
  // Byte by byte: GCC 12 warns falsely (-Wstringop-overflow) on vector::insert here with AVX2.
  for (const char ch : header) out.push_back(static_cast<unsigned char>(ch));
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x)
      for (int c = 0; c < 2; ++c) {
        const float v = Unknown(valid, y, x, flow(y, x)[c]);
        const auto* p = reinterpret_cast<const unsigned char*>(&v);
        out.insert(out.end(), p, p + 4);
      }
  return out;
}

cv::Mat2f DecodeNpyFlow(const std::vector<unsigned char>& b, const std::string& path) {
  static const unsigned char kMagic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
  if (b.size() < 10 || std::memcmp(b.data(), kMagic, 6) != 0) throw FileError(path, "not a .npy file (no \\x93NUMPY magic)");
  const int major = b[6];
  size_t header_len = 0, start = 0;
  if (major == 1) {
    header_len = b[8] | (b[9] << 8);
    start = 10;
  } else if (major == 2 || major == 3) {
    if (b.size() < 12) throw FileError(path, "truncated .npy header");
    header_len = b[8] | (b[9] << 8) | (b[10] << 16) | (static_cast<size_t>(b[11]) << 24);
    start = 12;
  } else {
    throw FileError(path, "unsupported .npy format version " + std::to_string(major));
  }
  if (header_len > 1 << 20 || b.size() < start + header_len) throw FileError(path, "truncated .npy header");
  const std::string h(b.begin() + start, b.begin() + start + header_len);
  auto value_after = [&](const std::string& key) {
    const size_t k = h.find("'" + key + "'");
    if (k == std::string::npos) throw FileError(path, "malformed .npy header (no '" + key + "')");
    const size_t colon = h.find(':', k);
    if (colon == std::string::npos) throw FileError(path, "malformed .npy header");
    size_t p = colon + 1;
    while (p < h.size() && std::isspace(static_cast<unsigned char>(h[p]))) ++p;
    return p;
  };
  // descr: '<f4' and the like.
  size_t p = value_after("descr");
  if (p >= h.size() || (h[p] != '\'' && h[p] != '"')) throw FileError(path, "malformed .npy header (descr)");
  const size_t q = h.find(h[p], p + 1);
  if (q == std::string::npos) throw FileError(path, "malformed .npy header (descr)");
  const std::string descr = h.substr(p + 1, q - p - 1);
  const bool f4 = descr == "<f4" || descr == ">f4" || descr == "=f4";
  const bool f8 = descr == "<f8" || descr == ">f8" || descr == "=f8";
  if (!f4 && !f8) throw FileError(path, ".npy holds '" + descr.substr(0, 16) + "'; a flow must be float32 or float64");
  const bool big_endian = descr[0] == '>';
  p = value_after("fortran_order");
  const bool fortran = h.compare(p, 4, "True") == 0;
  if (!fortran && h.compare(p, 5, "False") != 0) throw FileError(path, "malformed .npy header (fortran_order)");
  p = value_after("shape");
  if (p >= h.size() || h[p] != '(') throw FileError(path, "malformed .npy header (shape)");
  const size_t close = h.find(')', p);
  if (close == std::string::npos) throw FileError(path, "malformed .npy header (shape)");
  std::vector<int64_t> shape;
  std::string num;
  for (size_t i = p + 1; i <= close; ++i) {
    const char c = h[i];
    if (std::isdigit(static_cast<unsigned char>(c))) {
      if (num.size() > 12) throw FileError(path, "absurd .npy shape");
      num.push_back(c);
    } else if (c == ',' || c == ')' || std::isspace(static_cast<unsigned char>(c))) {
      if (!num.empty()) shape.push_back(std::stoll(num)), num.clear();
    } else {
      throw FileError(path, "malformed .npy header (shape)");
    }
  }
  if (shape.size() != 3 || shape[2] != 2)
    throw FileError(path, ".npy shape must be (H, W, 2) for a flow, got " + std::to_string(shape.size()) + " dimensions" +
                              (shape.size() == 3 ? " with last " + std::to_string(shape[2]) : std::string()));
  const int64_t hh = shape[0], ww = shape[1];
  if (AbsurdSize(ww, hh)) throw FileError(path, "absurd .npy dimensions " + std::to_string(hh) + "x" + std::to_string(ww));
  const size_t item = f4 ? 4 : 8;
  const size_t need = static_cast<size_t>(hh * ww * 2) * item;
  const size_t data = start + header_len;
  if (b.size() < data + need)
    throw FileError(path, "truncated .npy (" + std::to_string(b.size() - data) + " data bytes, shape needs " + std::to_string(need) + ")");
  cv::Mat2f flow(static_cast<int>(hh), static_cast<int>(ww));
  const unsigned char* d = b.data() + data;
  for (int64_t y = 0; y < hh; ++y)
    for (int64_t x = 0; x < ww; ++x)
      for (int64_t c = 0; c < 2; ++c) {
        const int64_t idx = fortran ? y + hh * (x + ww * c) : (y * ww + x) * 2 + c;
        unsigned char raw[8];
        std::memcpy(raw, d + idx * item, item);
        if (big_endian) std::reverse(raw, raw + item);
        float v;
        if (f4) {
          std::memcpy(&v, raw, 4);
        } else {
          double dv;
          std::memcpy(&dv, raw, 8);
          v = static_cast<float>(dv);
        }
        flow(static_cast<int>(y), static_cast<int>(x))[c] = v;
      }
  return flow;
}

cv::Mat2f ReadNpyFlow(const std::string& path) { return DecodeNpyFlow(ReadFileBytes(path), path); }

// ---------------------------------------------------------------------------------------------
// PFM flow. ReadPfm / EncodePfm hold 3-channel images in OpenCV's BGR order with RGB on disk, so
// the file's (u, v, third) is (third, v, u) in memory.

std::vector<unsigned char> EncodePfmFlow(const cv::Mat2f& flow, const cv::Mat1b& valid) {
  CheckMask(flow, valid, "PFM flow writer");
  cv::Mat3f bgr(flow.size());
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x)
      bgr(y, x) = cv::Vec3f(0.f, Unknown(valid, y, x, flow(y, x)[1]), Unknown(valid, y, x, flow(y, x)[0]));
  return EncodePfm(bgr);
}

cv::Mat2f ReadPfmFlow(const std::string& path) {
  const cv::Mat img = ReadPfm(path);
  if (img.channels() != 3)
    throw FileError(path, "PFM has 1 channel (Pf); a flow PFM has 3 (PF: u, v and a third that is dropped)");
  cv::Mat2f flow(img.size());
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3f p = img.at<cv::Vec3f>(y, x);
      flow(y, x) = cv::Vec2f(p[2], p[1]);
    }
  return flow;
}

// ---------------------------------------------------------------------------------------------
// Spring .flo5 (HDF5).

namespace {

const Hdf5PluginApi* Hdf5(std::string* why) {
  using Entry = const Hdf5PluginApi* (*)();
  auto entry = reinterpret_cast<Entry>(OpenPluginSymbol("libflowanything_hdf5.so", "fa_hdf5_plugin_api", "FLOWANYTHING_PLUGIN_DIR", why));
  const Hdf5PluginApi* api = entry ? entry() : nullptr;
  if (api && api->version != kHdf5PluginVersion) {
    if (why) *why = "libflowanything_hdf5.so is of another FlowAnything version";
    return nullptr;
  }
  return api;
}

const Hdf5PluginApi& Hdf5Or(const std::string& path) {
  std::string why;
  const Hdf5PluginApi* api = Hdf5(&why);
  if (!api) throw FileError(path, ".flo5 needs HDF5 (libhdf5-dev at build time): " + why);
  return *api;
}

}  // namespace

bool HaveFlo5() { return Hdf5(nullptr) != nullptr; }

cv::Mat2f ReadFlo5(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw FileError(path, "no such file");
  if (std::filesystem::is_directory(path, ec)) throw FileError(path, "is a directory, expected a file");
  const Hdf5PluginApi& api = Hdf5Or(path);
  cv::Mat2f flow;
  std::string error;
  if (!api.read(path, &flow, &error)) throw Error(error);
  return flow;
}

void WriteFlo5(const std::string& path, const cv::Mat2f& flow, const cv::Mat1b& valid) {
  CheckMask(flow, valid, ".flo5 writer");
  const Hdf5PluginApi& api = Hdf5Or(path);
  cv::Mat2f data = flow.clone();
  for (int y = 0; y < data.rows; ++y)
    for (int x = 0; x < data.cols; ++x)
      for (int c = 0; c < 2; ++c) data(y, x)[c] = Unknown(valid, y, x, data(y, x)[c]);
  std::string error;
  if (!api.write(path, data, &error)) throw Error(error);
}

}  // namespace fa
