#pragma once
// The few LibTorch API differences between Debian's libtorch-dev 1.13 and LibTorch 2.x (the
// `torch` wheel's own CMake package, or a LibTorch zip), in one place. Everything else we use is
// the same in both. Include it instead of spelling a version-specific call:
//   - autocast: 1.13 and 2.0-2.3 have one switch per device kind (set_enabled for CUDA,
//     set_cpu_enabled, set_autocast_{gpu,cpu}_dtype); 2.4 replaced them by calls that take the
//     device type (and deprecated the old ones);
//   - c10d: 1.13's ProcessGroupGloo/NCCL derive from c10d::ProcessGroup, 2.x's from c10d::Backend;
//     the calls we make (allreduce, broadcast, barrier, wait) are the same, so torch/distributed.cc
//     holds the concrete class and needs no alias;
//   - CUDA: torch::cuda::{is_available, device_count, synchronize} are the same in both; the
//     guards below compile on builds without CUDA.
#include <ATen/Context.h>
#include <ATen/autocast_mode.h>
#include <torch/types.h>
#include <torch/version.h>

#define FA_TORCH_VERSION_AT_LEAST(major, minor) \
  (TORCH_VERSION_MAJOR > (major) || (TORCH_VERSION_MAJOR == (major) && TORCH_VERSION_MINOR >= (minor)))

namespace fa::nets::compat {

inline bool AutocastEnabled(c10::DeviceType type) {
#if FA_TORCH_VERSION_AT_LEAST(2, 4)
  return at::autocast::is_autocast_enabled(type);
#else
  return type == c10::DeviceType::CPU ? at::autocast::is_cpu_enabled() : at::autocast::is_enabled();
#endif
}

inline void SetAutocast(c10::DeviceType type, bool enabled, at::ScalarType dtype) {
#if FA_TORCH_VERSION_AT_LEAST(2, 4)
  at::autocast::set_autocast_enabled(type, enabled);
  at::autocast::set_autocast_dtype(type, dtype);
#else
  if (type == c10::DeviceType::CPU) {
    at::autocast::set_cpu_enabled(enabled);
    at::autocast::set_autocast_cpu_dtype(dtype);
  } else {
    at::autocast::set_enabled(enabled);
    at::autocast::set_autocast_gpu_dtype(dtype);
  }
#endif
}

inline at::ScalarType AutocastDtype(c10::DeviceType type) {
#if FA_TORCH_VERSION_AT_LEAST(2, 4)
  return at::autocast::get_autocast_dtype(type);
#else
  return type == c10::DeviceType::CPU ? at::autocast::get_autocast_cpu_dtype() : at::autocast::get_autocast_gpu_dtype();
#endif
}

// torch.autocast(device_type, dtype) as a scope: ops in the scope run in `dtype` where autocast's
// tables say so (convolutions, matrix products) and in float32 where precision needs it; the
// weight-cast cache is cleared when the outermost scope ends, as the Python context manager does.
// `dtype` kUndefined (or kFloat): the scope changes nothing (fp32 training).
class AutocastScope {
 public:
  AutocastScope(c10::DeviceType type, at::ScalarType dtype)
      : type_(type), active_(dtype == at::kHalf || dtype == at::kBFloat16) {
    if (!active_) return;
    was_enabled_ = AutocastEnabled(type);
    was_dtype_ = AutocastDtype(type);
    SetAutocast(type, true, dtype);
    at::autocast::increment_nesting();
  }
  ~AutocastScope() {
    if (!active_) return;
    if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
    SetAutocast(type_, was_enabled_, was_dtype_);
  }
  AutocastScope(const AutocastScope&) = delete;
  AutocastScope& operator=(const AutocastScope&) = delete;

 private:
  c10::DeviceType type_;
  bool active_ = false, was_enabled_ = false;
  at::ScalarType was_dtype_ = at::kFloat;
};

// Full float32 on CUDA: TF32 off in cuBLAS matrix products (off by default) and in cuDNN
// convolutions (on by default), the two switches of torch.backends.{cuda.matmul,cudnn}.allow_tf32;
// both calls exist in 1.13 and 2.x. The device check (tools/device/cuda_check.sh) compares GPU
// outputs with float32 CPU references. No effect without CUDA.
inline void DisableTf32() {
  at::globalContext().setAllowTF32CuBLAS(false);
  at::globalContext().setAllowTF32CuDNN(false);
}

}  // namespace fa::nets::compat
