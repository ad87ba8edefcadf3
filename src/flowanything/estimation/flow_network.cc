#include "flowanything/estimation/flow_network.h"

#include "flowanything/util/plugin.h"

namespace fa {

const FlowNetworkPluginApi* FlowNetworkPlugin(std::string* why) {
  std::string reason;
  const auto* api = OpenPluginTable<FlowNetworkPluginApi>(kTorchPluginFile, "fa_torch_flow_api",
                                                          kFlowNetworkPluginVersion, &reason);
  if (!api && why) *why = TorchPluginMissing(reason);
  return api;
}

}  // namespace fa
