#pragma once
// The TorchScript door of the LibTorch plugin (libflowanything_torch.so): everything that needs
// LibTorch is opened on first use, so that commands without a TorchScript model or a network never
// load it (LibTorch costs about a second and 100 MB per process). This header is torch-free. The
// plugin's other doors stand beside their users: estimation/flow_network.h (RAFT, SEA-RAFT) and
// train/run_training.h (`flowanything train`).
#include <memory>
#include <string>

#include "flowanything/models/inference_engine.h"

namespace fa {

// The table the plugin exports through `extern "C" const TorchScriptPluginApi* fa_torch_plugin_api()`.
// Bump kTorchScriptPluginVersion when the table or any type it passes changes.
inline constexpr int kTorchScriptPluginVersion = 6;
struct TorchScriptPluginApi {
  int version = kTorchScriptPluginVersion;
  const char* torch_version = "";
  std::unique_ptr<InferenceEngine> (*load_torchscript)(const std::string& path, int threads) = nullptr;
  void (*save_torchscript)(const std::string& source, const std::string& path) = nullptr;
};

// The plugin's table, or nullptr when it is not available (not built, or LibTorch missing);
// *why then says so in one line.
const TorchScriptPluginApi* TorchPlugin(std::string* why = nullptr);

}  // namespace fa
