#pragma once
// Optical-flow estimators behind one interface: the networks (RAFT, RAFT-small, SEA-RAFT S/M/L,
// FlowFormer++, in the LibTorch plugin) and OpenCV's classical methods (DIS at its three presets, Farneback,
// DeepFlow), for users without weights and as baselines. `flowanything flow` and `eval --model`
// use this.
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {

struct FlowMethodOptions {
  // raft | raft-small | sea-raft-s | sea-raft-m | sea-raft-l | flowformer++ | a SEA-RAFT config .json (networks),
  // or dis-ultrafast | dis-fast | dis-medium | farneback | deepflow (OpenCV).
  std::string model = "dis-medium";
  std::string weights;          // networks: the checkpoint (.pth or .safetensors); required
  int iters = 0;                // networks: refinement iterations; 0: the model's default; >= 0
  int threads = 1;              // >= 1
  bool on_demand_corr = false;  // networks: memory-lean correlation (same results) for large images
  bool kitti_padding = false;   // RAFT: pad at the bottom like its KITTI evaluation
  // Networks: bit for bit the official outputs; false: fast numerics (nets/numerics.h: Winograd 3x3
  // convolutions where the CPU has them), within the reference tolerances.
  bool exact = false;
  bool random_weights = false;  // networks without --weights: random weights, for timing only
  std::optional<int> scale;     // SEA-RAFT: run at 2^scale of the input (calc_flow); unset: the config's
  // Networks: tiled inference, tile_h x tile_w tiles blended with Gaussian weights (FlowFormer++'s
  // official evaluation, nets/tiling.h); both 0: the whole image. Positive multiples of 8.
  int tile_h = 0;
  int tile_w = 0;
  std::string device = "cpu";   // networks: cpu | cuda | cuda:N | auto (a GPU when the build and the machine have one)
  // Throws OptionError naming the field.
  void Check() const;
};

struct FlowEstimate {
  cv::Mat2f flow;  // on img1's grid, (u, v) in pixels
  cv::Mat4f info;  // SEA-RAFT: raw mixture-of-Laplace parameters (w0, w1, beta0, beta1); else empty
};

class FlowMethod {
 public:
  virtual ~FlowMethod() = default;
  // img1, img2: 8-bit BGR of the same size. Throws fa::Error for bad input.
  virtual FlowEstimate Estimate(const cv::Mat3b& img1, const cv::Mat3b& img2) const = 0;
  virtual std::string name() const = 0;
  virtual bool is_network() const = 0;
};

// The method of options.model; loads weights now (errors name the file). Throws OptionError("model")
// for an unknown name.
std::unique_ptr<FlowMethod> MakeFlowMethod(const FlowMethodOptions& options);
std::vector<std::string> FlowMethodNames();
// How a model's official evaluation script runs it on a benchmark:
// - RAFT, RAFT-small (evaluate.py): Sintel 32 iterations; KITTI 24 with the padding at the bottom.
// - SEA-RAFT presets (evaluate.py with config/eval/sintel-*.json, kitti-*.json): scale 0 on Sintel
//   and KITTI (a config .json keeps its own scale); its config's iterations.
// - FlowFormer++ (evaluate_FlowFormer_tile.py): Sintel tiles 432x960 (validate_sintel), KITTI tiles
//   376x720 with zero padding to 376 rows (validate_kitti); 12 iterations.
// Other benchmarks ("middlebury", "generated"): the model's defaults.
struct EvalProtocol {
  int iters = 0;               // 0: the model's default
  int tile_h = 0, tile_w = 0;  // 0: untiled
  bool kitti_padding = false;  // RAFT: pad at the bottom
  std::optional<int> scale;    // SEA-RAFT; unset: the config's
};
EvalProtocol OfficialEvalProtocol(const std::string& model, const std::string& benchmark);

// SEA-RAFT's per-pixel uncertainty from its info: the expected absolute error of the mixture of
// Laplace distributions, sum_j softmax(w)_j * b_j with log b_0 = clamp(beta_0, 0, 10) and b_1 = 1
// (its training constants), averaged over x and y. In pixels.
cv::Mat1f UncertaintyFromInfo(const cv::Mat4f& info);

// Forward-backward consistency (Sundaram et al.): a pixel is occluded when the backward flow at its
// forward target does not bring it back: |F(x) + B(x + F(x))|^2 > alpha (|F|^2 + |B|^2) + beta,
// or when the target leaves the frame. 1 = occluded.
cv::Mat1b ForwardBackwardOcclusion(const cv::Mat2f& forward, const cv::Mat2f& backward, double alpha = 0.01,
                                   double beta = 0.5);

}  // namespace fa
