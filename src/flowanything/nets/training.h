// Training machinery of the official RAFT / SEA-RAFT trainers, written out so that one step
// reproduces them numerically (../shared/TRAINING.md §1.5, §2.3, §2.4):
//   - the sequence losses (RAFT: masked L1 averaged over all elements; SEA-RAFT: mixture-of-Laplace
//     NLL averaged over the valid finite entries), with the official metrics;
//   - AdamW as torch.optim.AdamW (1.13, single-tensor path) with its state exposed for checkpoints
//     (LibTorch's optimizer does not restore the learning rate, and its state is keyed by pointers);
//   - clip_grad_norm_ (global L2 norm, scaled by max/(norm + 1e-6) when that is < 1);
//   - OneCycleLR(anneal 'linear', pct_start, div_factor 25, final_div_factor 1e4) as a pure function.
#pragma once

#include <torch/types.h>

#include <cstdint>
#include <string>
#include <vector>

#include "flowanything/nets/flow_net.h"

namespace fa::nets {

struct LossOptions {
  double gamma = 0.8;      // weight gamma^(n-1-i) of prediction i of n
  double max_flow = 400;   // GT with ||flow|| >= max_flow is left out
};

struct LossMetrics {
  double epe = 0, px1 = 0, px3 = 0, px5 = 0;  // last prediction, over the loss mask (fractions)
};

struct SequenceLoss {
  torch::Tensor loss;  // scalar, differentiable
  LossMetrics metrics;
};

// The loss of the network's kind: RAFT's sequence_loss for Raft, SEA-RAFT's for SeaRaft.
// flow_gt (N, 2, H, W), valid (N, H, W) with 1 = valid (>= 0.5).
SequenceLoss ComputeSequenceLoss(const FlowNet& net, const FlowOutput& out, const torch::Tensor& flow_gt,
                                 const torch::Tensor& valid, const LossOptions& options);

// OneCycleLR with anneal_strategy 'linear' and three_phase false at scheduler step `step`
// (0 = before any scheduler.step()) for a schedule of `total_steps` (the official trainers use
// num_steps + 100). Rises from max_lr/div_factor to max_lr until step pct_start*total - 1, then
// falls to max_lr/div_factor/final_div_factor at total - 1.
double OneCycleLr(int64_t step, int64_t total_steps, double max_lr, double pct_start = 0.05,
                  double div_factor = 25, double final_div_factor = 1e4);

// clip_grad_norm_(params, max_norm) with norm type 2 over the parameters that have a gradient.
// Returns the total norm before clipping; the gradients are scaled in place.
double ClipGradNorm(const std::vector<torch::Tensor>& params, double max_norm);

// torch.cuda.amp.GradScaler (PyTorch 1.13 / 2.x defaults) for --precision fp16: the loss is
// multiplied by the scale before backward, the gradients divided by it before clipping; a step
// whose gradients hold an inf or NaN is skipped and halves the scale, and every `growth_interval`
// finite steps in a row double it. The state (scale, growth count) goes into checkpoints.
class LossScaler {
 public:
  struct Options {
    double init_scale = 65536.0;  // 2^16
    double growth_factor = 2.0;
    double backoff_factor = 0.5;
    int64_t growth_interval = 2000;
  };
  LossScaler() : LossScaler(Options{}) {}
  explicit LossScaler(Options options) : options_(options), scale_(options.init_scale) {}

  torch::Tensor Scale(const torch::Tensor& loss) const { return loss * scale_; }
  // Divides every defined gradient by the scale in place; returns true when all are finite.
  bool Unscale(const std::vector<torch::Tensor>& params) const;
  // After the step (taken or skipped): backoff on `found_inf`, else growth every growth_interval.
  void Update(bool found_inf);

  double scale() const { return scale_; }
  int64_t growth_tracker() const { return growth_tracker_; }
  void SetState(double scale, int64_t growth_tracker);  // std::invalid_argument unless scale > 0

 private:
  Options options_;
  double scale_;
  int64_t growth_tracker_ = 0;
};

struct AdamWOptions {
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8, weight_decay = 1e-2;
};

// torch.optim.AdamW (amsgrad off, maximize off), one state per parameter, keyed by position in the
// parameter list given at construction. Parameters whose grad is undefined are skipped, as PyTorch does.
class AdamW {
 public:
  AdamW(std::vector<torch::Tensor> params, AdamWOptions options);
  void ZeroGrad();  // zero_grad() of torch 1.13 (set_to_none=False): defined grads are zeroed
  void Step(double lr);
  const std::vector<torch::Tensor>& params() const { return params_; }

  // State for checkpoints: per parameter exp_avg, exp_avg_sq (undefined before its first step)
  // and its step count.
  struct ParamState {
    torch::Tensor exp_avg, exp_avg_sq;
    int64_t step = 0;
  };
  const std::vector<ParamState>& state() const { return state_; }
  // Replaces the state (sizes and shapes checked; std::invalid_argument otherwise), moved to the
  // device of its parameter (checkpoints are read on the CPU).
  void SetState(std::vector<ParamState> state);

 private:
  std::vector<torch::Tensor> params_;
  AdamWOptions options_;
  std::vector<ParamState> state_;
};

// One training step in the two halves of the official trainers, with room between them for the
// data-parallel gradient average (torch/trainer.cc averages there):
// BackwardPass zeroes the gradients, runs the forward pass under autocast to `amp` (kFloat: none),
// the sequence loss in float32 and the backward pass of the loss (times the scale with `scaler`).
SequenceLoss BackwardPass(FlowNet& net, AdamW& optimizer, const torch::Tensor& image1, const torch::Tensor& image2,
                          const torch::Tensor& flow_gt, const torch::Tensor& valid, const ForwardOptions& forward,
                          const LossOptions& loss, at::ScalarType amp, const LossScaler* scaler);

struct UpdateResult {
  double grad_norm = 0;   // of the (unscaled) gradients before clipping
  bool overflow = false;  // the scaler found an inf or NaN in the gradients
  bool applied = false;   // the AdamW update was made
};
// ApplyUpdate unscales the gradients (with `scaler`), clips them to `max_norm` (clip_grad_norm_),
// updates the scaler and makes the AdamW update at `lr`, unless the loss (`loss_finite` false), the
// gradient norm or the unscaled gradients are not finite: then the step is skipped.
UpdateResult ApplyUpdate(AdamW& optimizer, LossScaler* scaler, double max_norm, double lr, bool loss_finite);

}  // namespace fa::nets
