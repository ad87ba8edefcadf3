#include "flowanything/nets/flow_ops.h"

#include <torch/nn/functional/fold.h>
#include <torch/nn/functional/padding.h>
#include <torch/nn/functional/pooling.h>
#include <torch/nn/functional/upsampling.h>

#include <stdexcept>
#include <string>

namespace fa::nets {

namespace F = torch::nn::functional;

torch::Tensor NormalizeImage(const torch::Tensor& image) {
  // Same ops, same order as the official forward: 2 * (x / 255.0) - 1.0
  return 2 * (image / 255.0) - 1.0;
}

torch::Tensor CoordsGrid(int64_t n, int64_t h, int64_t w, const torch::TensorOptions& options) {
  const auto o = options.dtype(torch::kFloat32);
  const auto ys = torch::arange(h, o).view({h, 1}).expand({h, w});
  const auto xs = torch::arange(w, o).view({1, w}).expand({h, w});
  return torch::stack({xs, ys}, 0).unsqueeze(0).repeat({n, 1, 1, 1});
}

void CheckInputSize(int64_t h, int64_t w, const char* what) {
  if (h < 128 || w < 128) {
    throw std::invalid_argument(
        std::string(what) + ": input of " + std::to_string(h) + "x" + std::to_string(w) +
        " (HxW, after padding to a multiple of 8) is too small: both sides must be at least 128 px. "
        "The coarsest correlation level would be under 2 px and the official models return NaN there.");
  }
}

InputPadder::InputPadder(int64_t height, int64_t width, PadMode mode) : h_(height), w_(width) {
  const int64_t ph = (((h_ / 8) + 1) * 8 - h_) % 8;
  const int64_t pw = (((w_ / 8) + 1) * 8 - w_) % 8;
  if (mode == PadMode::kSintel) {
    pads_ = {pw / 2, pw - pw / 2, ph / 2, ph - ph / 2};
  } else {
    pads_ = {pw / 2, pw - pw / 2, 0, ph};
  }
}

torch::Tensor InputPadder::Pad(const torch::Tensor& x) const {
  if (!needed()) return x;
  return F::pad(x, F::PadFuncOptions({pads_[0], pads_[1], pads_[2], pads_[3]}).mode(torch::kReplicate));
}

torch::Tensor InputPadder::Unpad(const torch::Tensor& x) const {
  if (!needed()) return x;
  const int64_t ht = x.size(-2);
  const int64_t wd = x.size(-1);
  return x.slice(-2, pads_[2], ht - pads_[3]).slice(-1, pads_[0], wd - pads_[1]);
}

torch::Tensor ConvexWeights(const torch::Tensor& mask_logits) {
  const int64_t n = mask_logits.size(0);
  const int64_t h = mask_logits.size(2);
  const int64_t w = mask_logits.size(3);
  return torch::softmax(mask_logits.view({n, 1, 9, 8, 8, h, w}), 2);
}

torch::Tensor ConvexUpsample(const torch::Tensor& data, const torch::Tensor& weights) {
  const int64_t n = data.size(0);
  const int64_t c = data.size(1);
  const int64_t h = data.size(2);
  const int64_t w = data.size(3);
  auto up = F::unfold(data, F::UnfoldFuncOptions({3, 3}).padding(1));  // zero padding
  up = up.view({n, c, 9, 1, 1, h, w});
  up = torch::sum(weights * up, 2);   // (N, C, 8, 8, H, W)
  up = up.permute({0, 1, 4, 2, 5, 3});  // (N, C, H, 8, W, 8)
  return up.reshape({n, c, 8 * h, 8 * w});
}

torch::Tensor UpFlow8(const torch::Tensor& flow) {
  const std::vector<int64_t> size = {8 * flow.size(2), 8 * flow.size(3)};
  return 8 * F::interpolate(flow, F::InterpolateFuncOptions().size(size).mode(torch::kBilinear).align_corners(true));
}

torch::Tensor ResizeBilinear(const torch::Tensor& x, double factor) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .scale_factor(std::vector<double>{factor, factor})
                               .mode(torch::kBilinear)
                               .align_corners(false)
                               .recompute_scale_factor(false));
}

torch::Tensor ResizeArea(const torch::Tensor& x, double factor) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .scale_factor(std::vector<double>{factor, factor})
                               .mode(torch::kArea)
                               .recompute_scale_factor(false));
}

}  // namespace fa::nets
