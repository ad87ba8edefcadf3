#pragma once
// RAFT / SEA-RAFT behind the flow-network door (estimation/flow_network.h; exported by
// torch/plugin.cc), in torch/flow_network.cc.
#include <memory>

#include "flowanything/estimation/flow_network.h"

namespace fa {

std::unique_ptr<FlowNetwork> MakeNetsFlowNetwork(const FlowNetworkOptions& options);

}  // namespace fa
