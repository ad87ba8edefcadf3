// Helpers for fa_nets_test only (header-only; not part of the library): locating and decompressing
// the reference fixtures (read with fixture_io.h), the test device, comparing tensors.
#pragma once

#include <gtest/gtest.h>
#include <torch/types.h>

#include <algorithm>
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

#include "flowanything/nets/fixture_io.h"
#include "flowanything/nets/flow_net.h"
#include "flowanything/nets/torch_compat.h"
#include "flowanything/nets/zip.h"

namespace fa::nets::testing {

// $FA_REFERENCE_DIR when set (tools/device/cuda_check.sh: the fixtures it carried), else
// FA_SOURCE_DIR/../shared/data/reference.
inline std::string RefDir() {
  const char* env = std::getenv("FA_REFERENCE_DIR");
  if (env && *env) return env;
  return std::string(FA_SOURCE_DIR) + "/../shared/data/reference";
}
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

using fixtures::LoadNpy;
using fixtures::LoadRgb;

inline torch::Tensor RefImage(const std::string& input, int which) {
  return LoadRgb(RefDir() + "/inputs/" + input + "_img" + std::to_string(which) + ".png");
}

// The device of the reference tests: $FA_TEST_DEVICE (cpu, cuda, cuda:N; default cpu). Models and
// inputs go there; results are compared on the CPU. On a GPU, TF32 is turned off (cuDNN allows it
// by default: 10-bit mantissas in every convolution), so that the comparison is float32 against
// float32. Tests that check our CPU kernels bit for bit, or the host memory policy, stay on the CPU.
inline std::string TestDeviceName() {
  const char* env = std::getenv("FA_TEST_DEVICE");
  return env && *env ? env : "cpu";
}
inline torch::Device TestDevice() {
  static const torch::Device device = [] {
    const torch::Device d = ResolveDevice(TestDeviceName());
    if (!d.is_cpu()) compat::DisableTf32();
    return d;
  }();
  return device;
}
inline bool OnGpu() { return !TestDevice().is_cpu(); }
// RefImage on the test device.
inline torch::Tensor DevImage(const std::string& input, int which) { return RefImage(input, which).to(TestDevice()); }

// The tolerances of the reference tests on a GPU (docs/networks.md, "The device check"). On the
// CPU our outputs are bit-identical to the references and the CPU tolerances stand. cuDNN and
// cuBLAS sum the same float32 products in other orders and with other algorithms (implicit GEMM,
// Winograd, split-K), so each op is off by ~1e-6 relative instead of 0, and the recurrent
// iterations feed every flow back into the next correlation lookup: the official code's own CPU
// variations (2 threads, oneDNN off, float64: up to 4.4e-5 px after 12 iterations, growing with
// the iteration count; reference README "Tolerances") are the same effect at smaller per-op noise.
// Bound: max|diff| <= kGpuRel * max(1, max|ref|) for outputs (2e-4: 3.8e-3 px on RAFT-small's 19 px
// flows, ~10x what ~10x the CPU noise would give), kGpuIntermediateRel for recorded intermediates,
// kGpuRel relative for losses, kGpuGradRel for per-parameter gradient norms. The [ref] lines print
// every measured max|diff| beside its bound.
constexpr double kGpuRel = 2e-4;
constexpr double kGpuIntermediateRel = 1e-3;
constexpr double kGpuGradRel = 1e-2;
// `cpu_tol` on the CPU; on a GPU the larger of it and rel * max(1, scale).
inline double DeviceTol(double cpu_tol, double scale = 1.0, double rel = kGpuRel) {
  return OnGpu() ? std::max(cpu_tol, rel * std::max(1.0, scale)) : cpu_tol;
}
inline double MaxAbs(const torch::Tensor& t) { return t.detach().abs().max().to(torch::kCPU).item<double>(); }

// Moves both to the CPU in float64 (outputs may live on the test device).
inline double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  if (a.sizes() != b.sizes()) return 1e30;
  return (a.detach().to(torch::kCPU, torch::kFloat64) - b.detach().to(torch::kCPU, torch::kFloat64)).abs().max().item<double>();
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// The batch of the official one-step training references (fixture_io.h), on the CPU; .To(TestDevice()).
using fixtures::TrainBatch;
inline TrainBatch ReferenceTrainBatch() { return fixtures::ReferenceTrainBatch(RefDir()); }

}  // namespace fa::nets::testing
