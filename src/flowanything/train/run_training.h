#pragma once
// The training door of the LibTorch plugin: `flowanything train`'s run is in
// libflowanything_torch.so (torch/trainer.cc), opened on first use; this header is torch-free.
// cli/train_command.cc is its user, as `generate` is RunDataset's.
#include <string>

#include "flowanything/train/train_callbacks.h"
#include "flowanything/train/train_options.h"

namespace fa::train {

// The table the plugin exports through `extern "C" const TrainingPluginApi* fa_torch_train_api()`.
// Bump kTrainingPluginVersion when the table or any type it passes (TrainOptions!) changes.
inline constexpr int kTrainingPluginVersion = 2;
struct TrainingPluginApi {
  int version = kTrainingPluginVersion;
  // Runs (or resumes) a training run; throws fa::Error for bad input.
  void (*run_training)(const TrainOptions& options, const TrainCallbacks& callbacks, TrainResult* result) = nullptr;
};

// True when the plugin can train; otherwise *why says why in one line.
bool TrainingAvailable(std::string* why);

// Runs (or resumes) the run of `options` (docs/training.md). Throws fa::Error when LibTorch is not
// available or for bad input.
TrainResult RunTraining(const TrainOptions& options, const TrainCallbacks& callbacks);

}  // namespace fa::train
