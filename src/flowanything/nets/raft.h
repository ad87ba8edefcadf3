// RAFT (Teed & Deng 2020) as princeton-vl/RAFT defines it, full and small. Parameter and buffer
// names and shapes are those of the official state dict without the DataParallel "module."
// prefix (full: 179 entries incl. 10 BatchNorm aliases; small: 106).
#pragma once

#include <memory>

#include "flowanything/nets/flow_net.h"

namespace fa::nets {

struct RaftConfig {
  bool small = false;  // small: hidden 96, context 64, radius 3; full: 128, 128, radius 4
  int iters = 12;      // default iterations (the official forward's default)
  int corr_levels = 4;
  int corr_radius() const { return small ? 3 : 4; }
  int hidden_dim() const { return small ? 96 : 128; }
  int context_dim() const { return small ? 64 : 128; }
};

class Raft : public FlowNet {
 public:
  explicit Raft(const RaftConfig& config);
  ~Raft() override;

  // Official RAFT.forward(image1, image2, iters, flow_init): flow_predictions are the `iters`
  // upsampled flows, flow_low = coords1 - coords0 (the test_mode output).
  FlowOutput Forward(const torch::Tensor& image1, const torch::Tensor& image2,
                     const ForwardOptions& options = {}) override;
  std::string Name() const override { return config_.small ? "raft-small" : "raft"; }
  int DefaultIters() const override { return config_.iters; }
  bool PadsInternally() const override { return false; }
  std::string CheckpointPrefix() const override { return "module."; }
  const RaftConfig& config() const { return config_; }

  struct Parts;  // the submodules (fnet, cnet, update_block)

 private:
  RaftConfig config_;
  std::unique_ptr<Parts> parts_;
};

}  // namespace fa::nets
