// Layers whose inference can run on oneDNN kernels LibTorch does not use, under fast numerics
// (numerics.h): same options, parameters, names, initialisation and training behaviour as the
// torch::nn modules they extend, and LibTorch's forward, bit for bit, whenever the fast path does
// not apply. The fast paths round differently from LibTorch (about 1e-6 relative per layer; flows
// within the reference tolerances, 1e-4 px, of the official ones; docs/performance.md) and are
// taken only when fast numerics are on for the calling thread (Estimate turns them on unless
// EstimateOptions::exact), autograd is off, the tensors are float32 on the CPU, and this build has
// oneDNN (libdnnl-dev, FA_NETS_HAVE_DNNL).
//
// Conv2d: 3x3, stride 1, dilation 1, one group, numeric zero padding, at least 16 input channels
//   -> oneDNN's Winograd F(4x4, 3x3): 36 instead of 144 multiplications per 4x4 output tile and
//   channel pair, 2-3x faster than the direct convolution LibTorch uses, where the CPU runs it
//   (oneDNN 2.x: AVX-512; WinogradAvailable()). 1x5 with padding (0, 2) and 5x1 with (2, 0) (RAFT's
//   separable GRU) -> our one-dimensional Winograd F(4, 5) (winograd_1d.h). The transformed
//   weights are cached (per input shape for oneDNN's) and remade when the weight tensor changes
//   (its storage or version counter), so training between two inference calls is seen. 1x1,
//   stride 1, one group, no padding -> Matmul below.
// ConvPair: two such convolutions of one input as one of their stacked weights. ConvBatchNorm: a
// convolution with the eval-mode BatchNorm after it folded into its weights. InstanceNorm: our own
// pass per plane.
// Linear, Matmul: oneDNN's matrix product (about 200 GFLOP/s on one core here, against 50-100 for
//   LibTorch's OpenBLAS on these shapes).
#pragma once

#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/functional/instancenorm.h>
#include <torch/nn/modules/instancenorm.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>
#include <torch/types.h>

#include <memory>
#include <ostream>
#include <utility>

namespace fa::nets {

struct FastConvCache;  // a convolution's oneDNN primitives and transformed weights (layers.cc)
std::shared_ptr<FastConvCache> NewFastConvCache();

class Conv2dImpl : public torch::nn::Conv2dImpl {
 public:
  using torch::nn::Conv2dImpl::Conv2dImpl;
  torch::Tensor forward(const torch::Tensor& input);

 private:
  std::shared_ptr<FastConvCache> cache_ = NewFastConvCache();
};
TORCH_MODULE(Conv2d);

// Two convolutions of the same input with the same geometry (a GRU's update and reset gates):
// under the fast path's conditions, one convolution of their stacked weights (one input transform,
// one larger product; the stacked weights are remade when either's weights change), split into
// a's and b's outputs (views of one tensor); otherwise a(x) and b(x), bit for bit. Not a module:
// it holds no parameters of its own. Thread-safe.
class ConvPair {
 public:
  ConvPair();
  std::pair<torch::Tensor, torch::Tensor> operator()(Conv2dImpl& a, Conv2dImpl& b, const torch::Tensor& x);

 private:
  struct State;
  std::shared_ptr<State> state_;
};

// A convolution and the BatchNorm after it (eval mode, affine, running statistics): under the
// fast path's conditions, one convolution of the folded weights w * g / sqrt(var + eps) and bias
// (b - mean) * g / sqrt(var + eps) + beta (remade when any of the six tensors changes), through the
// fast kernels where they apply and LibTorch's convolution elsewhere; otherwise bn(conv(x)), bit
// for bit. Not a module. Thread-safe.
class ConvBatchNorm {
 public:
  ConvBatchNorm();
  torch::Tensor operator()(Conv2dImpl& conv, torch::nn::BatchNorm2dImpl& bn, const torch::Tensor& x);

 private:
  struct State;
  std::shared_ptr<State> state_;
};

// m(x) for an InstanceNorm2d without affine parameters or running statistics (RAFT's feature
// encoder): under the fast path's conditions our own pass per plane (mean, then the variance about
// it, then the normalised plane: the plane stays in cache after the first read; the planes in
// parallel); otherwise LibTorch's, bit for bit. A function, not a subclass: LibTorch does not
// export what a subclass of its InstanceNorm2dImpl needs.
torch::Tensor InstanceNorm(torch::nn::InstanceNorm2dImpl& m, const torch::Tensor& x);

class LinearImpl : public torch::nn::LinearImpl {
 public:
  using torch::nn::LinearImpl::LinearImpl;
  torch::Tensor forward(const torch::Tensor& input);
};
TORCH_MODULE(Linear);

// The conditions above for a tensor: fast numerics on for this thread, autograd and CPU autocast
// off, float32 on the CPU. Other fast paths (corr.cc) use it too.
bool FastPathFor(const torch::Tensor& t);

// x @ weight^T + bias: oneDNN's product under the conditions above, else torch::linear (PyTorch's
// F.linear, which folds the bias into the GEMM for 2-D and contiguous 3-D inputs).
torch::Tensor LinearProduct(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias);

// a @ b as torch::matmul for (..., M, K) x (..., K, N) with equal batch dimensions (or b 2-D);
// oneDNN's product under the conditions above, else torch::matmul's.
torch::Tensor Matmul(const torch::Tensor& a, const torch::Tensor& b);

// True when this build has oneDNN and the CPU runs its Winograd convolution (checked once on a
// 64 -> 64 channel 3x3 convolution of a 32x32 input).
bool WinogradAvailable();

// Number of Conv2d forwards the Winograd path computed, and of products (Matmul, Linear, 1x1
// Conv2d) oneDNN computed, in this process (for tests and benches).
int64_t WinogradForwardCount();
int64_t OnednnMatmulCount();

// True when this build has oneDNN (FA_NETS_HAVE_DNNL): the products above then run on it under fast
// numerics on any x86-64 CPU; the Winograd convolution needs WinogradAvailable() as well.
bool OnednnAvailable();

}  // namespace fa::nets
