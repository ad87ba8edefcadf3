// Reading the reference fixtures (../shared/data/reference): .npy arrays, PNG images and the batch
// of the one-step training references. Header-only, not part of the library; used by fa_nets_test
// (test_support.h) and by fa_nets_bench's training mode. Needs LibTorch and zlib only: PNGs are
// read with OpenCV when the including target defines FA_NETS_TEST_OPENCV, else with the small
// decoder below (8-bit gray / gray+alpha / RGB / RGBA, non-interlaced: what the fixtures are), so
// that the tests build on a machine with PyTorch and nothing else (tools/device/cuda_check.sh).
#pragma once

#include <torch/types.h>
#include <zlib.h>

#if FA_NETS_TEST_OPENCV
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#endif

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "flowanything/nets/zip.h"

namespace fa::nets::fixtures {

// 8-bit RGB, rows packed (stride 3 * width).
struct Rgb8 {
  int width = 0, height = 0;
  std::vector<uint8_t> data;
};

// PNG without OpenCV: 8-bit color types 0, 2, 4, 6, no interlace; alpha is dropped, gray expanded.
inline Rgb8 DecodePng(const std::vector<uint8_t>& b, const std::string& what) {
  static const uint8_t kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (b.size() < 8 || std::memcmp(b.data(), kSig, 8) != 0) throw std::runtime_error(what + ": not a PNG");
  auto be32 = [&](size_t p) {
    return (static_cast<uint32_t>(b[p]) << 24) | (static_cast<uint32_t>(b[p + 1]) << 16) |
           (static_cast<uint32_t>(b[p + 2]) << 8) | static_cast<uint32_t>(b[p + 3]);
  };
  uint32_t w = 0, h = 0;
  int depth = 0, color = -1, interlace = 0;
  std::vector<uint8_t> idat;
  size_t p = 8;
  bool end = false;
  while (!end && p + 12 <= b.size()) {
    const uint32_t len = be32(p);
    const std::string type(reinterpret_cast<const char*>(b.data() + p + 4), 4);
    if (len > b.size() - p - 12) throw std::runtime_error(what + ": truncated PNG chunk " + type);
    const uint8_t* d = b.data() + p + 8;
    if (type == "IHDR") {
      if (len < 13) throw std::runtime_error(what + ": short IHDR");
      w = be32(p + 8);
      h = be32(p + 12);
      depth = d[8];
      color = d[9];
      interlace = d[12];
    } else if (type == "IDAT") {
      idat.insert(idat.end(), d, d + len);
    } else if (type == "IEND") {
      end = true;
    }
    p += 12 + static_cast<size_t>(len);
  }
  int channels = 0;
  switch (color) {
    case 0: channels = 1; break;
    case 2: channels = 3; break;
    case 4: channels = 2; break;
    case 6: channels = 4; break;
    default: break;
  }
  if (w == 0 || h == 0 || w > (1u << 15) || h > (1u << 15) || depth != 8 || channels == 0 || interlace != 0) {
    throw std::runtime_error(what + ": unsupported PNG (want 8-bit gray/RGB(A), not interlaced; color type " +
                             std::to_string(color) + ", depth " + std::to_string(depth) + ")");
  }
  const size_t stride = static_cast<size_t>(w) * channels;
  std::vector<uint8_t> raw(static_cast<size_t>(h) * (stride + 1));
  uLongf raw_len = static_cast<uLongf>(raw.size());
  if (uncompress(raw.data(), &raw_len, idat.data(), static_cast<uLong>(idat.size())) != Z_OK || raw_len != raw.size()) {
    throw std::runtime_error(what + ": corrupt PNG image data");
  }
  // Undo the per-row filters (PNG spec section 9) in place, over the previous unfiltered row.
  std::vector<uint8_t> px(static_cast<size_t>(h) * stride);
  const size_t bpp = static_cast<size_t>(channels);
  for (uint32_t y = 0; y < h; ++y) {
    const uint8_t filter = raw[y * (stride + 1)];
    const uint8_t* in = raw.data() + y * (stride + 1) + 1;
    uint8_t* row = px.data() + y * stride;
    const uint8_t* up = y > 0 ? row - stride : nullptr;
    for (size_t x = 0; x < stride; ++x) {
      const int a = x >= bpp ? row[x - bpp] : 0, u = up ? up[x] : 0, c = (x >= bpp && up) ? up[x - bpp] : 0;
      int pred = 0;
      switch (filter) {
        case 0: pred = 0; break;
        case 1: pred = a; break;
        case 2: pred = u; break;
        case 3: pred = (a + u) / 2; break;
        case 4: {
          const int pp = a + u - c, pa = std::abs(pp - a), pb = std::abs(pp - u), pc = std::abs(pp - c);
          pred = (pa <= pb && pa <= pc) ? a : (pb <= pc ? u : c);
          break;
        }
        default: throw std::runtime_error(what + ": bad PNG filter " + std::to_string(filter));
      }
      row[x] = static_cast<uint8_t>(in[x] + pred);
    }
  }
  Rgb8 out;
  out.width = static_cast<int>(w);
  out.height = static_cast<int>(h);
  out.data.resize(static_cast<size_t>(w) * h * 3);
  for (size_t i = 0; i < static_cast<size_t>(w) * h; ++i) {
    const uint8_t* s = px.data() + i * bpp;
    for (int k = 0; k < 3; ++k) out.data[i * 3 + k] = channels >= 3 ? s[k] : s[0];
  }
  return out;
}

// An 8-bit RGB image file (OpenCV where the target has it, else PNG through DecodePng).
inline Rgb8 ReadRgb8(const std::string& path) {
#if FA_NETS_TEST_OPENCV
  cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error(path + ": cannot read image");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  Rgb8 out;
  out.width = rgb.cols;
  out.height = rgb.rows;
  out.data.resize(static_cast<size_t>(rgb.cols) * rgb.rows * 3);
  for (int y = 0; y < rgb.rows; ++y) std::memcpy(out.data.data() + static_cast<size_t>(y) * rgb.cols * 3, rgb.ptr(y), rgb.cols * 3);
  return out;
#else
  return DecodePng(ReadFileBytes(path), path);
#endif
}

// An image as (1, 3, H, W) float32 RGB in 0..255.
inline torch::Tensor LoadRgb(const std::string& path) {
  Rgb8 im = ReadRgb8(path);
  torch::Tensor t = torch::from_blob(im.data.data(), {im.height, im.width, 3}, torch::kUInt8).clone();
  return t.permute({2, 0, 1}).unsqueeze(0).to(torch::kFloat32).contiguous();
}

// .npy v1.0/v2.0, little-endian float32 ('<f4'), C order.
inline torch::Tensor LoadNpy(const std::string& path) {
  const std::vector<uint8_t> b = ReadFileBytes(path);
  if (b.size() < 10 || std::memcmp(b.data(), "\x93NUMPY", 6) != 0) throw std::runtime_error(path + ": not .npy");
  const int major = b[6];
  size_t header_len, start;
  if (major == 1) {
    header_len = b[8] | (b[9] << 8);
    start = 10;
  } else {
    header_len = b[8] | (b[9] << 8) | (b[10] << 16) | (static_cast<size_t>(b[11]) << 24);
    start = 12;
  }
  const std::string header(b.begin() + start, b.begin() + start + header_len);
  if (header.find("'<f4'") == std::string::npos || header.find("'fortran_order': False") == std::string::npos) {
    throw std::runtime_error(path + ": only little-endian float32 C-order .npy is supported: " + header);
  }
  const size_t l = header.find('(', header.find("'shape'"));
  const size_t r = header.find(')', l);
  std::vector<int64_t> shape;
  std::string dims = header.substr(l + 1, r - l - 1);
  size_t pos = 0;
  while (pos < dims.size()) {
    const size_t comma = dims.find(',', pos);
    const std::string tok = dims.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    if (tok.find_first_of("0123456789") != std::string::npos) shape.push_back(std::stoll(tok));
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  torch::Tensor t = torch::empty(shape, torch::kFloat32);
  const size_t nbytes = static_cast<size_t>(t.numel()) * 4;
  if (start + header_len + nbytes != b.size()) throw std::runtime_error(path + ": size mismatch");
  std::memcpy(t.data_ptr(), b.data() + start + header_len, nbytes);
  return t;
}

// The batch of the official one-step training references: sintel_alley_128x160 and
// rubberwhale_128x160, images (N,3,H,W) 0..255, flow (N,2,H,W) from *_flow_gt.npy, valid (N,H,W).
struct TrainBatch {
  torch::Tensor image1, image2, flow, valid;
  TrainBatch To(const torch::Device& device) const {
    return {image1.to(device), image2.to(device), flow.to(device), valid.to(device)};
  }
};
inline TrainBatch ReferenceTrainBatch(const std::string& ref_dir) {
  TrainBatch b;
  std::vector<torch::Tensor> i1, i2, fl, va;
  for (const char* name : {"sintel_alley_128x160", "rubberwhale_128x160"}) {
    const std::string base = ref_dir + "/inputs/" + name;
    i1.push_back(LoadRgb(base + "_img1.png"));
    i2.push_back(LoadRgb(base + "_img2.png"));
    fl.push_back(LoadNpy(base + "_flow_gt.npy").permute({2, 0, 1}).unsqueeze(0));
    va.push_back(LoadNpy(base + "_valid.npy").unsqueeze(0));
  }
  b.image1 = torch::cat(i1, 0);
  b.image2 = torch::cat(i2, 0);
  b.flow = torch::cat(fl, 0).contiguous();
  b.valid = torch::cat(va, 0);
  return b;
}

}  // namespace fa::nets::fixtures
