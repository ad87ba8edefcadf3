// Conv2d: torch::nn::Conv2d (same options, parameters, names and training behaviour) whose
// forward can run 3x3, stride-1 convolutions with oneDNN's Winograd algorithm in inference.
//
// Winograd F(4x4, 3x3) computes a 3x3 convolution with 36 instead of 144 multiplications per 4x4
// output tile and channel pair. On this project's x86-64 VM (AVX-512) it runs 2-3x faster than the
// direct convolution LibTorch uses, with a different rounding: about 2e-6 of the output's range
// per convolution, and flows within the reference tolerances (1e-4 px) of the official ones, not
// bit for bit (docs/performance.md). It is taken only when all of these hold, else the forward is
// LibTorch's, bit for bit:
//   - fast numerics are on for the calling thread (numerics.h: Estimate turns them on unless
//     EstimateOptions::exact);
//   - autograd is off (NoGradGuard / inference), the input is a 4-D float32 CPU tensor;
//   - kernel 3x3, stride 1, dilation 1, one group, zero padding given as numbers;
//   - this build has oneDNN (libdnnl-dev, FA_NETS_HAVE_DNNL) and the CPU runs its Winograd kernels
//     for this shape (oneDNN 2.x: AVX-512 only); WinogradAvailable() tells.
// The transformed weights are cached per input shape and remade when the weight tensor changes
// (its storage or version counter), so training between two inference calls is seen.
#pragma once

#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

#include <memory>

namespace fa::nets {

class Conv2dImpl : public torch::nn::Conv2dImpl {
 public:
  using torch::nn::Conv2dImpl::Conv2dImpl;
  torch::Tensor forward(const torch::Tensor& input);

  struct WinogradCache;  // the oneDNN primitives and weights of each input shape (conv2d.cc)

 private:
  std::shared_ptr<WinogradCache> winograd_;
};
TORCH_MODULE(Conv2d);

// True when this build has oneDNN and the CPU runs its Winograd convolution (checked once on a
// 64 -> 64 channel 3x3 convolution of a 32x32 input).
bool WinogradAvailable();

// Number of Conv2d forwards the Winograd path computed in this process (for tests and benches).
int64_t WinogradForwardCount();

}  // namespace fa::nets
