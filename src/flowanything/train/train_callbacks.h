#pragma once
// What a training run reports to its caller and asks of it (the CLI passes these in; the trainer
// never prints or installs signal handlers itself). Torch-free.
#include <cstdint>
#include <functional>
#include <string>

namespace fa::train {

struct TrainProgress {
  int64_t step = 0;         // optimizer steps done
  int64_t total = 0;        // steps of the run
  int64_t first_step = 0;   // steps done before this process started (resume)
  double loss = 0;
  double s_per_step = 0;
};

struct TrainCallbacks {
  std::function<bool()> stop_requested;                  // polled every step: true = checkpoint and return
  std::function<void(const TrainProgress&)> on_step;     // after each step (rank 0 only)
  std::function<void(const std::string&)> info;          // one-line messages (rank 0 only)
};

// What RunTraining returns.
struct TrainResult {
  int64_t steps_done = 0;
  bool stopped = false;       // stopped early by stop_requested (a checkpoint was written)
  std::string final_weights;  // RUN/final.pth when the run completed
};

}  // namespace fa::train
