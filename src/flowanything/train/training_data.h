#pragma once
// The training stream: the mixed datasets of a data spec, a deterministic order, augmentation, and
// worker threads that load batches ahead of the step. Sample k of the run (k = step * batch +
// slot, over all processes) is a pure function of (seed, k): its dataset index comes from the
// permutation of epoch k / size, its augmentation from Rng(seed, k). A run resumed at step s, a run
// with other thread counts and a data-parallel run whose rank r takes slots [r*b, (r+1)*b) of each
// global batch therefore see exactly the same samples.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "flowanything/train/augment.h"
#include "flowanything/train/flow_datasets.h"

namespace fa::train {

struct TrainingDataOptions {
  std::string spec;          // data spec (data_spec.h)
  int crop_h = 368, crop_w = 496;
  bool augment = true;       // false: --no-augment (centre crop only)
  uint64_t seed = 1234;
  void Check() const;
};

class TrainingData {
 public:
  // Lists every item of the spec (throws fa::Error naming the folder of an empty or unreadable one).
  explicit TrainingData(const TrainingDataOptions& options);
  int64_t size() const;  // samples in the mix, weights applied
  // The dataset sample used for global sample number k (index into the weighted mix).
  const SampleRef& RefFor(int64_t k) const;
  // Loads and augments sample k. A sample that cannot be read is skipped: the next candidate of the
  // permutation is tried (k's replacement is deterministic too) and *skipped gets one entry
  // "NAME: message" per failure. Throws fa::Error only when 100 candidates in a row fail.
  TrainSample Load(int64_t k, std::vector<std::string>* skipped) const;
  // "fa:out/set x2 (120 samples) + kitti:/data/kitti (200)"
  std::string Describe() const;
  // Warnings from listing the data, one line each, for the user (e.g. FlyingChairs without its
  // split file, which then trains on the validation pairs too).
  const std::vector<std::string>& Notes() const;
  // The augmentation used for the samples of spec item `item` (DefaultAugmentFor, adjusted for the
  // official stage mixes; see training_data.cc).
  const AugmentOptions& AugmentFor(int item) const;
  int items() const;

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

struct Batch {
  int64_t step = 0;                   // 0-based optimizer step this batch is for
  std::vector<TrainSample> samples;   // this process's slots, in slot order
  std::vector<std::string> skipped;   // failures met while loading it
};

// Loads batches for steps first_step, first_step+1, ... on `workers` threads, up to `prefetch`
// batches ahead. Each batch holds the slots [slot_begin, slot_begin + slots) of the global batch
// of size global_batch.
class BatchLoader {
 public:
  BatchLoader(const TrainingData& data, int64_t first_step, int global_batch, int slot_begin, int slots,
              int workers, int prefetch);
  ~BatchLoader();  // stops the workers
  BatchLoader(const BatchLoader&) = delete;
  BatchLoader& operator=(const BatchLoader&) = delete;
  Batch Next();    // blocks until the next step's batch is ready; rethrows a worker's fa::Error

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace fa::train
