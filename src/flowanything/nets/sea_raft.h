// SEA-RAFT (Wang, Lipson & Deng 2024) as princeton-vl/SEA-RAFT defines it. Parameter and buffer
// names and shapes are those of the official state dict (S: 276 entries incl. 20 BatchNorm aliases;
// M/L: 472).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "flowanything/nets/flow_net.h"

namespace fa::nets {

// The fields of the official JSON configs (config/eval/*.json, config/train/*.json) that shape the
// network or its evaluation. Unknown JSON fields are ignored.
struct SeaRaftConfig {
  std::string name = "spring-S";
  std::string pretrain = "resnet18";  // backbone depth: resnet18 -> blocks [2,2,2], resnet34 -> [3,4,6]
  int dim = 128;                      // hidden = context dim
  int radius = 4;                     // correlation radius (4 levels always)
  int num_blocks = 2;                 // ConvNeXt blocks in the update
  int initial_dim = 64;
  std::vector<int> block_dims = {64, 128, 256};
  int iters = 4;        // default refinements (fnet/update_block exist only if > 0)
  bool use_var = true;  // mixture-of-Laplace variance terms (loss only)
  double var_min = 0;
  double var_max = 10;
  int scale = -1;  // evaluation scale: calc_flow runs at 2^scale of the input

  std::vector<int> Blocks() const;  // per-stage BasicBlock counts from `pretrain`
  int corr_levels() const { return 4; }
  int corr_channels() const { return 4 * (2 * radius + 1) * (2 * radius + 1); }

  // "S", "M", "L" (case-insensitive, also "sea-raft-s" ...): config/eval/spring-{S,M,L}.json.
  static SeaRaftConfig Preset(const std::string& name);
  // Parses an official JSON config file; throws std::invalid_argument naming the file.
  static SeaRaftConfig FromJsonFile(const std::string& path);
  static SeaRaftConfig FromJsonString(const std::string& json, const std::string& what = "config");
};

class SeaRaft : public FlowNet {
 public:
  explicit SeaRaft(const SeaRaftConfig& config);
  ~SeaRaft() override;

  // Official RAFT.forward(image1, image2, iters, test_mode=True) plus train-mode use: pads
  // internally (sintel mode), returns iters + 1 predictions (flow and info), unpadded.
  FlowOutput Forward(const torch::Tensor& image1, const torch::Tensor& image2,
                     const ForwardOptions& options = {}) override;
  std::string Name() const override { return name_; }
  int DefaultIters() const override { return config_.iters; }
  bool PadsInternally() const override { return true; }
  int EvalScale() const override { return config_.scale; }
  std::string CheckpointPrefix() const override { return ""; }
  const SeaRaftConfig& config() const { return config_; }

  struct Parts;

 private:
  SeaRaftConfig config_;
  std::string name_;
  std::unique_ptr<Parts> parts_;
};

// The per-pixel negative log-likelihood of the official mixture-of-Laplace loss (the `nf` maps of
// RAFT.forward with test_mode=False): info (N, 4, H, W) = (w0, w1, beta0, beta1); log b0 =
// clamp(beta0, 0, var_max), log b1 = clamp(beta1, var_min, 0) (both 0 without use_var). Returns
// (N, 2, H, W), one NLL per flow component.
torch::Tensor SeaRaftMixtureNll(const torch::Tensor& flow, const torch::Tensor& info,
                                const torch::Tensor& flow_gt, const SeaRaftConfig& config);

}  // namespace fa::nets
