#include "flowanything/models/torch_plugin.h"

#include "flowanything/util/plugin.h"

namespace fa {

const TorchScriptPluginApi* TorchPlugin(std::string* why) {
  return OpenTorchPluginTable<TorchScriptPluginApi>("fa_torch_plugin_api", kTorchScriptPluginVersion, why);
}

bool HaveTorch() { return TorchPlugin() != nullptr; }

std::unique_ptr<InferenceEngine> LoadTorchScriptEngine(const std::string& path, int threads) {
  std::string why;
  const TorchScriptPluginApi* api = TorchPlugin(&why);
  if (!api) throw FileError(path, "TorchScript models need " + why);
  return api->load_torchscript(path, threads);
}

void SaveTorchScriptModule(const std::string& source, const std::string& path) {
  std::string why;
  const TorchScriptPluginApi* api = TorchPlugin(&why);
  if (!api) throw FileError(path, "cannot write a TorchScript module: " + why);
  api->save_torchscript(source, path);
}

}  // namespace fa
