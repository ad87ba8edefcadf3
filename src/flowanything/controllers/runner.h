#pragma once
// Dataset runs: many images on all cores, bounded memory, crash-safe and resumable, sharded across
// machines, optionally streamed into tar shards. Coordination only: the plan (run_plan.h) decides
// what to do, a sink (sample_sink.h) stores samples, the failure log records bad inputs, and the
// caller supplies stop checks and progress reporting. The CLI's `generate` is a thin layer over it.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "flowanything/controllers/input_list.h"
#include "flowanything/controllers/run_plan.h"
#include "flowanything/dataset/sample_writer.h"
#include "flowanything/generator/pair_generator.h"
#include "flowanything/generator/scene_loader.h"

namespace fa {

// Loads one input; throws fa::Error for bad input (recorded as a failure, the run goes on). Any
// other exception is a programming error and stops the run.
using SceneLoader = std::function<LoadedScene(const InputItem&)>;

struct RunOptions {
  WriterOptions writer;      // formats and layout of the written samples
  int workers = 0;           // pairs made at once (a photo's pairs are shared); 0: one per core; >= 0
  int pairs_per_image = 1;   // >= 1
  uint64_t seed = 0;         // run seed; pair seeds derive from it, the stem and the pair index
  bool resume = false;       // continue an interrupted run in the folder
  bool overwrite = false;    // start afresh over an existing dataset
  long max_failures = -1;    // abort once more inputs than this have failed; -1: never; >= -1
  Shard shard;               // which inputs this process makes
  int tar_shard_size = 1000; // samples per tar with Layout::kWebDataset; >= 1
  // Throws OptionError naming the field when a value is out of range.
  void Check() const;
};

// Supplied by the caller: nothing in the library prints or installs signal handlers.
struct RunHooks {
  std::function<bool()> stop_requested;                  // polled between pairs; true: stop cleanly
  std::function<void(long total)> on_start;              // samples to make this run
  std::function<void()> on_sample;                       // one sample written
  // An input failed; `message` may name option fields (FieldRef, util/error.h: SpellFields spells them).
  std::function<void(const std::string& stage, const std::string& message)> on_failure;
};

struct RunSummary {
  long written = 0, skipped = 0, failed = 0;  // samples; failed counts inputs
  double seconds = 0;
  bool interrupted = false, aborted = false;
  // Summed over workers, in ms: loading (photo, depth, models, MPI), rendering, writing.
  double load_ms = 0, render_ms = 0, write_ms = 0;
  long short_of_objects = 0;  // samples with fewer moving objects placed than requested
  long fill_adjusted = 0;     // samples whose motion the fill budget redrew or scaled
  double PairsPerSecond() const { return seconds > 0 ? written / seconds : 0; }
};

// Runs the dataset into `out_dir`. Sample ids are "<stem>_<pair:03d>"; pair seeds come from
// SampleSeed(seed, stem, pair), so results do not depend on workers, order or shards.
RunSummary RunDataset(const std::vector<InputItem>& items, const SceneLoader& load, const RunOptions& options,
                      const std::string& out_dir, const RunHooks& hooks = {});

// Names of the run's files for a shard.
inline std::string ManifestName(const Shard& s) { return ManifestFileName(s.Suffix()); }
inline std::string FailuresName(const Shard& s) { return FailuresFileName(s.Suffix()); }

}  // namespace fa
