#include "flowanything/models/torch_plugin.h"

#include "flowanything/util/plugin.h"

namespace fa {

const TorchPluginApi* TorchPlugin(std::string* why) {
  std::string reason;
  using Entry = const TorchPluginApi* (*)();
  auto entry = reinterpret_cast<Entry>(
      OpenPluginSymbol("libflowanything_torch.so", "fa_torch_plugin_api", "FLOWANYTHING_PLUGIN_DIR", &reason));
  const TorchPluginApi* api = entry ? entry() : nullptr;
  if (api && api->version != kTorchPluginVersion) {
    reason = "libflowanything_torch.so is of another FlowAnything version (rebuild it)";
    api = nullptr;
  }
  if (!api && why)
    *why = "LibTorch is not available: " + reason +
           " (build with LibTorch: Debian package libtorch-dev, cmake -DFLOWANYTHING_WITH_TORCH=ON)";
  return api;
}

bool HaveTorch() { return TorchPlugin() != nullptr; }

std::unique_ptr<InferenceEngine> LoadTorchScriptEngine(const std::string& path, int threads) {
  std::string why;
  const TorchPluginApi* api = TorchPlugin(&why);
  if (!api) throw FileError(path, "TorchScript models need " + why);
  return api->load_torchscript(path, threads);
}

void SaveTorchScriptModule(const std::string& source, const std::string& path) {
  std::string why;
  const TorchPluginApi* api = TorchPlugin(&why);
  if (!api) throw FileError(path, "cannot write a TorchScript module: " + why);
  api->save_torchscript(source, path);
}

}  // namespace fa
