#pragma once
// The LibTorch plugin (libflowanything_torch.so): everything that needs LibTorch, opened on first
// use so that commands without a TorchScript model or a network never load it (LibTorch costs
// about a second and 100 MB per process). This header is torch-free.
#include <memory>
#include <string>

#include "flowanything/models/inference_engine.h"
#include "flowanything/nets/flow_estimator.h"

namespace fa::train {
struct TrainOptions;    // train/train_options.h
struct TrainCallbacks;  // train/train_callbacks.h
struct TrainResult;
}  // namespace fa::train

namespace fa {

// A flow network (RAFT, SEA-RAFT) made by the plugin; see estimation/flow_method.h for the options.
// The options are the networks' own (torch-free header of fa_nets; nothing of it is linked here).
using FlowNetworkOptions = nets::EstimatorOptions;
class FlowNetwork {
 public:
  virtual ~FlowNetwork() = default;
  // 8-bit BGR images of one size -> flow (u, v) and, for SEA-RAFT, info (w0, w1, beta0, beta1).
  // Throws fa::Error for bad input.
  virtual void Estimate(const cv::Mat3b& img1, const cv::Mat3b& img2, cv::Mat2f* flow, cv::Mat4f* info) const = 0;
  virtual std::string name() const = 0;
};

// The table the plugin exports through `extern "C" const TorchPluginApi* fa_torch_plugin_api()`.
// Bump kTorchPluginVersion when the table or any type it passes changes.
inline constexpr int kTorchPluginVersion = 4;
struct TorchPluginApi {
  int version = kTorchPluginVersion;
  const char* torch_version = "";
  std::unique_ptr<InferenceEngine> (*load_torchscript)(const std::string& path, int threads) = nullptr;
  void (*save_torchscript)(const std::string& source, const std::string& path) = nullptr;
  // Builds the network and loads its weights; throws fa::Error naming the file or the model.
  std::unique_ptr<FlowNetwork> (*make_flow_network)(const FlowNetworkOptions& options) = nullptr;
  // `flowanything train`: runs (or resumes) a training run; throws fa::Error for bad input.
  void (*run_training)(const train::TrainOptions& options, const train::TrainCallbacks& callbacks,
                       train::TrainResult* result) = nullptr;
};

// The plugin's table, or nullptr when it is not available (not built, or LibTorch missing);
// *why then says so in one line.
const TorchPluginApi* TorchPlugin(std::string* why = nullptr);

}  // namespace fa
