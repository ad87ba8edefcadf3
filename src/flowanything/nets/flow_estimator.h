// Torch-free inference API over fa::nets (this header includes no LibTorch headers; link fa_nets).
//
//   fa::nets::EstimatorOptions o;
//   o.model = "sea-raft-s";  o.weights = "Tartan-C-T-TSKH-spring540x960-S.pth";  o.threads = 4;
//   fa::nets::FlowEstimator est(o);                  // throws on bad names or checkpoints
//   fa::nets::FlowField f = est.Estimate({rgb1, w, h}, {rgb2, w, h});
//   float u = f.flow[2 * (y * f.width + x)], v = f.flow[2 * (y * f.width + x) + 1];
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace fa::nets {

// 8-bit RGB (not BGR), interleaved, row-major. `row_stride` in bytes; 0 = 3 * width.
struct RgbImage {
  const uint8_t* data = nullptr;
  int width = 0;
  int height = 0;
  size_t row_stride = 0;
};

struct FlowField {
  int width = 0;
  int height = 0;
  std::vector<float> flow;  // height * width * 2: (u, v) per pixel, u = x displacement, pixels
  std::vector<float> info;  // SEA-RAFT: height * width * 4 raw (w0, w1, beta0, beta1); else empty
};

struct EstimatorOptions {
  std::string model = "raft";  // raft, raft-small, sea-raft-s|m|l, flowformer++, or a SEA-RAFT config .json
  std::string weights;         // .pth or .safetensors; empty = random weights (testing only)
  int iters = 0;               // <= 0: the model's default
  // torch intra-op threads (process-wide), at most: before each pair, fewer where other processes
  // keep cores busy (ThreadShare, thread_share.h); <= 0 leaves the count unchanged
  int threads = 1;
  std::optional<int> scale;    // SEA-RAFT evaluation scale (default: the config's, -1 for spring)
  bool on_demand_corr = false; // memory-lean correlation for large images
  bool kitti_padding = false;  // RAFT, FlowFormer++: pad at the bottom (evaluate.py kitti mode)
  // Bit for bit the official outputs; false: fast numerics within the reference tolerances
  // (EstimateOptions::exact, numerics.h).
  bool exact = false;
  // > 0 (both): tiled inference as FlowFormer++'s official evaluation (tiling.h, EstimateTiled):
  // overlapping tile_h x tile_w tiles (multiples of 8), Gaussian-blended, zero padding to one tile;
  // padding, scale and info do not apply. 0: the whole image at once.
  int tile_h = 0;
  int tile_w = 0;
  // cpu | cuda | cuda:N | auto (ResolveDevice in flow_net.h): where the weights and activations
  // live; images and results are copied to and from it.
  std::string device = "cpu";
};

class FlowEstimator {
 public:
  explicit FlowEstimator(const EstimatorOptions& options);
  ~FlowEstimator();
  FlowEstimator(const FlowEstimator&) = delete;
  FlowEstimator& operator=(const FlowEstimator&) = delete;

  // Flow from image1 to image2 (same size; each side >= 128 px after padding and scaling,
  // FlowFormer++: >= 32 px).
  // Throws std::invalid_argument for bad input.
  FlowField Estimate(const RgbImage& image1, const RgbImage& image2) const;
  std::string model_name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fa::nets
