#include "flowanything/train/run_training.h"

#include "flowanything/util/error.h"
#include "flowanything/util/plugin.h"

namespace fa::train {
namespace {

const TrainingPluginApi* TrainingPlugin(std::string* why) {
  return OpenTorchPluginTable<TrainingPluginApi>("fa_torch_train_api", kTrainingPluginVersion, why);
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
