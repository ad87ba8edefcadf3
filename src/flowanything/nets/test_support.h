// Helpers for fa_nets_test only (header-only; not part of the library): locating and decompressing
// the reference fixtures, reading .npy and PNG files, comparing tensors.
#pragma once

#include <gtest/gtest.h>
#include <torch/types.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "flowanything/nets/zip.h"

namespace fa::nets::testing {

inline std::string RefDir() { return std::string(FA_SOURCE_DIR) + "/../shared/data/reference"; }
inline bool HaveRef() { return std::filesystem::is_directory(RefDir()); }

#define FA_REQUIRE_REF()                                                                          \
  do {                                                                                            \
    if (!::fa::nets::testing::HaveRef())                                                          \
      GTEST_SKIP() << "reference fixtures not found at " << ::fa::nets::testing::RefDir();       \
  } while (0)

// A per-process temporary directory, removed at exit.
inline const std::filesystem::path& TempDir() {
  static const std::filesystem::path dir = [] {
    std::string tmpl = (std::filesystem::temp_directory_path() / "fa_nets_test_XXXXXX").string();
    if (!mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
    static struct Cleanup {
      std::filesystem::path p;
      ~Cleanup() {
        std::error_code ec;
        std::filesystem::remove_all(p, ec);
      }
    } cleanup{tmpl};
    return std::filesystem::path(tmpl);
  }();
  return dir;
}

// Decompressed reference weights (once per process). `file`: raft_small_seed0.pth,
// raft_full_seed0.pth, sea_raft_S_seed0.pth, sea_raft_S_seed0.safetensors.
inline std::string RefWeights(const std::string& file) {
  static std::mutex mu;
  std::lock_guard<std::mutex> lock(mu);
  const auto out = TempDir() / file;
  if (std::filesystem::exists(out)) return out.string();
  std::string cmd;
  if (file.rfind("sea_raft_S_seed0", 0) == 0) {
    cmd = "tar -xJf '" + RefDir() + "/sea_raft_S_seed0/sea_raft_S_seed0_weights.tar.xz' -C '" +
          TempDir().string() + "'";
  } else {
    const std::string model = file.substr(0, file.size() - 4);
    cmd = "xz -dc '" + RefDir() + "/" + model + "/" + file + ".xz' > '" + out.string() + "'";
  }
  if (std::system(cmd.c_str()) != 0 || !std::filesystem::exists(out)) {
    throw std::runtime_error("could not decompress " + file + " (" + cmd + ")");
  }
  return out.string();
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

// A PNG as (1, 3, H, W) float32 RGB in 0..255.
inline torch::Tensor LoadRgb(const std::string& path) {
  cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error(path + ": cannot read image");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  torch::Tensor t = torch::from_blob(rgb.data, {rgb.rows, rgb.cols, 3}, torch::kUInt8).clone();
  return t.permute({2, 0, 1}).unsqueeze(0).to(torch::kFloat32).contiguous();
}

inline torch::Tensor RefImage(const std::string& input, int which) {
  return LoadRgb(RefDir() + "/inputs/" + input + "_img" + std::to_string(which) + ".png");
}

inline double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  if (a.sizes() != b.sizes()) return 1e30;
  return (a.to(torch::kFloat64) - b.to(torch::kFloat64)).abs().max().item<double>();
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// The batch of the official one-step training references: sintel_alley_128x160 and
// rubberwhale_128x160, images (N,3,H,W) 0..255, flow (N,2,H,W) from *_flow_gt.npy, valid (N,H,W).
struct TrainBatch {
  torch::Tensor image1, image2, flow, valid;
};
inline TrainBatch ReferenceTrainBatch() {
  TrainBatch b;
  std::vector<torch::Tensor> i1, i2, fl, va;
  for (const char* name : {"sintel_alley_128x160", "rubberwhale_128x160"}) {
    i1.push_back(RefImage(name, 1));
    i2.push_back(RefImage(name, 2));
    fl.push_back(LoadNpy(RefDir() + "/inputs/" + name + "_flow_gt.npy").permute({2, 0, 1}).unsqueeze(0));
    va.push_back(LoadNpy(RefDir() + "/inputs/" + name + "_valid.npy").unsqueeze(0));
  }
  b.image1 = torch::cat(i1, 0);
  b.image2 = torch::cat(i2, 0);
  b.flow = torch::cat(fl, 0).contiguous();
  b.valid = torch::cat(va, 0);
  return b;
}

}  // namespace fa::nets::testing
