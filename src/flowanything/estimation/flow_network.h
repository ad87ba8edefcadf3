#pragma once
// The flow-network door of the LibTorch plugin: RAFT and SEA-RAFT (nets/) are built and run inside
// libflowanything_torch.so, opened on first use; this header is torch-free. FlowMethod
// (flow_method.h) is its user.
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "flowanything/nets/flow_estimator.h"

namespace fa {

// The networks' own options (a torch-free header of fa_nets; nothing of fa_nets is linked here).
using FlowNetworkOptions = nets::EstimatorOptions;

// A flow network made by the plugin.
class FlowNetwork {
 public:
  virtual ~FlowNetwork() = default;
  // 8-bit BGR images of one size -> flow (u, v) and, for SEA-RAFT, info (w0, w1, beta0, beta1).
  // Throws fa::Error for bad input.
  virtual void Estimate(const cv::Mat3b& img1, const cv::Mat3b& img2, cv::Mat2f* flow, cv::Mat4f* info) const = 0;
  virtual std::string name() const = 0;
};

// The table the plugin exports through `extern "C" const FlowNetworkPluginApi* fa_torch_flow_api()`.
// Bump kFlowNetworkPluginVersion when the table or any type it passes changes.
inline constexpr int kFlowNetworkPluginVersion = 3;
struct FlowNetworkPluginApi {
  int version = kFlowNetworkPluginVersion;
  // Builds the network and loads its weights; throws fa::Error naming the file or the model.
  std::unique_ptr<FlowNetwork> (*make_flow_network)(const FlowNetworkOptions& options) = nullptr;
};

// The plugin's table, or nullptr with *why set (one line) when LibTorch is not available.
const FlowNetworkPluginApi* FlowNetworkPlugin(std::string* why);

}  // namespace fa
