#include "flowanything/estimation/flow_network.h"

#include "flowanything/util/plugin.h"

namespace fa {

const FlowNetworkPluginApi* FlowNetworkPlugin(std::string* why) {
  return OpenTorchPluginTable<FlowNetworkPluginApi>("fa_torch_flow_api", kFlowNetworkPluginVersion, why);
}

}  // namespace fa
