#pragma once
// Layering test input (test layering_door_violation expects the include check to fail on it): a
// plugin door in models/ that names the trainer's types from two floors up, as
// models/torch_plugin.h once did. Nothing includes this file.
#include <string>

namespace fa::train {
struct TrainOptions;
}  // namespace fa::train

namespace fa {
struct WrongWayDoor {
  void (*run_training)(const train::TrainOptions& options) = nullptr;
};
}  // namespace fa
