#include "flowanything/train/run_training.h"

#include "flowanything/util/error.h"
#include "flowanything/util/plugin.h"

namespace fa::train {
namespace {

const TrainingPluginApi* TrainingPlugin(std::string* why) {
  std::string reason;
  const auto* api =
      OpenPluginTable<TrainingPluginApi>(kTorchPluginFile, "fa_torch_train_api", kTrainingPluginVersion, &reason);
  if (!api && why) *why = TorchPluginMissing(reason);
  return api;
}

}  // namespace

bool TrainingAvailable(std::string* why) { return TrainingPlugin(why) != nullptr; }

TrainResult RunTraining(const TrainOptions& options, const TrainCallbacks& callbacks) {
  std::string why;
  const TrainingPluginApi* api = TrainingPlugin(&why);
  if (!api) throw Error("train needs the LibTorch plugin: " + why);
  TrainResult result;
  api->run_training(options, callbacks, &result);
  return result;
}

}  // namespace fa::train
