#pragma once
// Which inputs a run of a sharded job takes, and the file-name suffix of its manifest, failure log
// and tars (the dataset layout names files, so this lives beside it; dataset/layout.h).
#include <string>

namespace fa {

// Shard i of n: the inputs whose stem hashes (FNV-1a, 64 bit) to i modulo n. Membership depends on
// the stem alone, so shards never overlap, need no shared listing, and their union is the input.
struct Shard {
  int index = 0, count = 1;
  static Shard Parse(const std::string& text);  // "i/n"; OptionError("shard")
  // SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT, else JOB_COMPLETION_INDEX with `count` (the
  // Kubernetes Indexed Job's completions); {0, 1} when neither is set.
  static Shard FromEnvironment(int count);
  bool Contains(const std::string& stem) const;
  // "" for a single shard, else "-shard-00003-of-00010": appended to manifest/failures/run names.
  std::string Suffix() const;
  // Tar names of this shard: "shard-" or "shard-00003-of-00010-", then 6 digits and ".tar".
  std::string TarPrefix() const;
};

}  // namespace fa
