// Small shared pieces of RAFT and SEA-RAFT: input normalisation, padding, coordinate grids,
// upsampling of 1/8-resolution predictions and the input-size check.
#pragma once

#include <torch/types.h>

#include <array>
#include <cstdint>

namespace fa::nets {

// 2 * (x / 255) - 1, the normalisation both models apply to 0..255 RGB input.
torch::Tensor NormalizeImage(const torch::Tensor& image);

// (N, 2, H, W) pixel coordinates, channel 0 = x (column), channel 1 = y (row), float32.
torch::Tensor CoordsGrid(int64_t n, int64_t h, int64_t w, const torch::TensorOptions& options);

// Both models need the coarsest correlation level ((H/8)/8) to be at least 2 px: otherwise the
// official bilinear sampler divides by zero and returns NaN. Throws std::invalid_argument for a
// (padded) input side under 128 px. `what` prefixes the message.
void CheckInputSize(int64_t h, int64_t w, const char* what);

// RAFT's InputPadder: pads H and W up to a multiple of 8 with replicate padding.
// kSintel: padding split evenly (left = pw/2, right = pw - pw/2, top = ph/2, bottom = ph - ph/2);
// kKitti: horizontal split the same way, all vertical padding at the bottom.
enum class PadMode { kSintel, kKitti };
class InputPadder {
 public:
  InputPadder(int64_t height, int64_t width, PadMode mode = PadMode::kSintel);
  torch::Tensor Pad(const torch::Tensor& x) const;    // (N, C, H, W) -> padded
  torch::Tensor Unpad(const torch::Tensor& x) const;  // crops the padding off again (a view)
  // (left, right, top, bottom)
  const std::array<int64_t, 4>& pads() const { return pads_; }
  int64_t padded_height() const { return h_ + pads_[2] + pads_[3]; }
  int64_t padded_width() const { return w_ + pads_[0] + pads_[1]; }
  bool needed() const { return pads_[0] + pads_[1] + pads_[2] + pads_[3] > 0; }

 private:
  int64_t h_, w_;
  std::array<int64_t, 4> pads_;
};

// Convex upsampling x8. `mask_logits` is (N, 576, H, W) read as (9 neighbours, 8 sub-rows,
// 8 sub-cols); ConvexWeights takes the softmax over the neighbours. ConvexUpsample combines the
// zero-padded 3x3 neighbourhood of `data` (N, C, H, W) with them into (N, C, 8H, 8W). Scale flow
// by 8 before calling (RAFT/SEA-RAFT do; SEA-RAFT's info is not scaled).
torch::Tensor ConvexWeights(const torch::Tensor& mask_logits);
torch::Tensor ConvexUpsample(const torch::Tensor& data, const torch::Tensor& weights);

// RAFT-small's upsampling: 8 * bilinear resize to (8H, 8W) with align_corners=True.
torch::Tensor UpFlow8(const torch::Tensor& flow);

// Bilinear resize by `factor` (align_corners=False, the factor passed to the kernel as
// F.interpolate(scale_factor=...) does). 'area' variant = adaptive average pooling.
torch::Tensor ResizeBilinear(const torch::Tensor& x, double factor);
torch::Tensor ResizeArea(const torch::Tensor& x, double factor);

}  // namespace fa::nets
