#pragma once
// The run folder of `flowanything train` on disk (the layout and records: train/run_files.h): the
// lock and the debris of a kill, config.json, the initial and final weights, checkpoints written,
// read and rotated. Only rank 0 of a data-parallel run holds one. Every file appears complete or
// not at all (written under a temporary name and renamed).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flowanything/train/run_files.h"
#include "flowanything/train/train_options.h"
#include "flowanything/util/dir_lock.h"

namespace fa {
namespace nets {
class FlowNet;
class AdamW;
}  // namespace nets

struct CheckpointRef {
  int64_t step = 0;
  std::string dir;
};

// Complete checkpoints (state.json present, in a folder renamed into place), oldest first.
std::vector<CheckpointRef> ListCheckpoints(const std::string& checkpoint_dir);

class RunFolder {
 public:
  // Opens `dir`: a run folder that already holds a run is refused unless `resume`; the folder is
  // created, locked for the life of this object, and cleared of half-written checkpoints.
  RunFolder(const std::string& dir, bool resume);
  const std::string& dir() const { return dir_; }

  void WriteConfig(const train::TrainOptions& o) const;
  void WriteInitialWeights(nets::FlowNet& net) const;
  // Writes checkpoint `state.step` (weights, optimizer moments, state.json last) and removes all
  // but the newest `keep`.
  void WriteCheckpoint(const train::CheckpointState& state, nets::FlowNet& net, const nets::AdamW& opt, int keep) const;
  // The log lines of steps <= `step` (to cut log.jsonl back to a checkpoint when resuming).
  std::vector<nlohmann::json> LogUpTo(int64_t step) const;
  // Returns the path written.
  std::string WriteFinalWeights(nets::FlowNet& net) const;

 private:
  std::string dir_;
  std::optional<DirLock> lock_;
};

// Loads the weights and optimizer state of checkpoint `c` into `net` and `opt`; returns its state.
// Throws fa::FileError / fa::Error naming the file.
train::CheckpointState ReadCheckpoint(const CheckpointRef& c, nets::FlowNet& net, nets::AdamW& opt);

}  // namespace fa
