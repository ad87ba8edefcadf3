// One-dimensional Winograd convolution F(4, 5) for the 1x5 and 5x1 convolutions of RAFT's
// separable ConvGRU (sep_conv_gru.h): each run of 4 outputs along the kernel's axis comes from 8
// transformed inputs with 8 multiplications per channel pair instead of 20, and the 8 products over
// the channels are one batched matrix product (nets::Matmul, oneDNN's under fast numerics).
//
// The transforms are Toom-Cook's for the points 0, 1, -1, 2, -2, 1/2, -1/2 and infinity (Lavin &
// Gray 2016): y = A^T [(G g) . (B^T d)] for a tile d of 8 inputs, a kernel g of 5 taps and 4
// outputs y; they round differently from a direct convolution (about 1e-6 relative, test
// Winograd1d.*), so Conv2d takes this path under fast numerics only (layers.h).
#pragma once

#include <torch/types.h>

namespace fa::nets {

// The kernel's axis: kWidth for a 1x5 kernel (padding (0, 2)), kHeight for a 5x1 (padding (2, 0)).
enum class Winograd1dAxis { kWidth, kHeight };

// The transformed weights (8, K, C) of a (K, C, 1, 5) or (K, C, 5, 1) float32 weight.
torch::Tensor Winograd1dWeights(const torch::Tensor& weight);

// The convolution (stride 1, zero padding 2 on the axis, "same" size) of a float32 CPU input
// (N, C, H, W) with weights from Winograd1dWeights and an optional bias (K): (N, K, H, W).
torch::Tensor Winograd1dConv(const torch::Tensor& input, const torch::Tensor& transformed_weights,
                             const torch::Tensor& bias, Winograd1dAxis axis);

}  // namespace fa::nets
