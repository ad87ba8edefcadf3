// libflowanything_torch.so's exports: the only extern "C" of the plugin. Each table is declared in
// the domain header that uses it (the doors), and filled from the functions of this module's own
// headers, so no prototype is copied by hand.
#include <torch/version.h>

#include "flowanything/estimation/flow_network.h"
#include "flowanything/models/torch_plugin.h"
#include "flowanything/torch/nets_flow_network.h"
#include "flowanything/torch/torchscript_engine.h"
#include "flowanything/torch/trainer.h"
#include "flowanything/train/run_training.h"

#define FA_PLUGIN_EXPORT extern "C" __attribute__((visibility("default")))

FA_PLUGIN_EXPORT const fa::TorchScriptPluginApi* fa_torch_plugin_api() {
  static const fa::TorchScriptPluginApi api = [] {
    fa::TorchScriptPluginApi a;
    a.torch_version = TORCH_VERSION;
    a.load_torchscript = &fa::LoadTorchScript;
    a.save_torchscript = &fa::SaveTorchScript;
    return a;
  }();
  return &api;
}

FA_PLUGIN_EXPORT const fa::FlowNetworkPluginApi* fa_torch_flow_api() {
  static const fa::FlowNetworkPluginApi api = [] {
    fa::FlowNetworkPluginApi a;
    a.make_flow_network = &fa::MakeNetsFlowNetwork;
    return a;
  }();
  return &api;
}

FA_PLUGIN_EXPORT const fa::train::TrainingPluginApi* fa_torch_train_api() {
  static const fa::train::TrainingPluginApi api = [] {
    fa::train::TrainingPluginApi a;
    a.run_training = &fa::RunTrainingEntry;
    return a;
  }();
  return &api;
}
