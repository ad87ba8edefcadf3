#pragma once
// Dataset runs: many images on all cores, bounded memory, crash-safe and resumable, sharded across
// machines, optionally streamed into tar shards. The CLI's `generate` is a thin layer over this.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "flowanything/dataset/input_list.h"
#include "flowanything/dataset/pair_generator.h"
#include "flowanything/dataset/sample_writer.h"

namespace fa {

// Shard i of n: the inputs whose stem hashes (FNV-1a, 64 bit) to i modulo n. Membership depends on
// the stem alone, so shards never overlap, need no shared listing, and their union is the input.
struct Shard {
  int index = 0, count = 1;
  static Shard Parse(const std::string& text);  // "i/n"
  // SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT, else JOB_COMPLETION_INDEX with `count` (the
  // Kubernetes Indexed Job's completions); {0, 1} when neither is set.
  static Shard FromEnvironment(int count);
  bool Contains(const std::string& stem) const;
  // "" for a single shard, else "-shard-00003-of-00010": appended to manifest/failures/run names.
  std::string Suffix() const;
};

// One image loaded and ready: the scene (MPIs built) and what the manifest says about it.
struct LoadedScene {
  std::string image_path, depth_source, stem, depth_kind;
  int planes = 64;
  std::unique_ptr<ImageScene> scene;
  std::shared_ptr<const std::vector<unsigned char>> img1_png;  // the photo's PNG bytes, if reusable
};
using SceneLoader = std::function<LoadedScene(const InputItem&)>;

struct RunOptions {
  WriterOptions writer;
  int workers = 0;  // 0: one per core
  int pairs_per_image = 1;
  uint64_t seed = 0;
  bool resume = false;
  bool overwrite = false;    // start afresh over an existing dataset
  long max_failures = -1;    // abort once more inputs than this have failed; < 0: never
  Shard shard;
  int tar_shard_size = 1000; // samples per tar with Layout::kWebDataset
  bool quiet = false;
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
                      const std::string& out_dir);

// Names of the run's files for a shard.
std::string ManifestName(const Shard& s);
std::string FailuresName(const Shard& s);

// Installs SIGINT/SIGTERM handlers that ask a running RunDataset to stop after the pairs in hand.
void InstallStopHandlers();

}  // namespace fa
