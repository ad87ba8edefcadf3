#pragma once
// The trainer behind the training door (train/run_training.h; exported by torch/plugin.cc).
#include "flowanything/train/run_training.h"

namespace fa {

// Runs (or resumes) a training run; every failure is fa::Error with a one-line message.
void RunTrainingEntry(const train::TrainOptions& options, const train::TrainCallbacks& callbacks,
                      train::TrainResult* result);

}  // namespace fa
