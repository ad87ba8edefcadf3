#include "flowanything/dataset/shard.h"

#include <cstdio>
#include <cstdlib>

#include "flowanything/util/error.h"
#include "flowanything/util/rng.h"

namespace fa {

Shard Shard::Parse(const std::string& text) {
  Shard s;
  char slash = 0;
  if (std::sscanf(text.c_str(), "%d%c%d", &s.index, &slash, &s.count) != 3 || slash != '/' || s.count < 1 ||
      s.index < 0 || s.index >= s.count)
    throw OptionError("shard", ": expected i/n with 0 <= i < n, got '" + text + "'");
  return s;
}

Shard Shard::FromEnvironment(int count) {
  const char* slurm_id = std::getenv("SLURM_ARRAY_TASK_ID");
  const char* slurm_n = std::getenv("SLURM_ARRAY_TASK_COUNT");
  if (slurm_id && slurm_n) return Parse(std::string(slurm_id) + "/" + slurm_n);
  const char* k8s = std::getenv("JOB_COMPLETION_INDEX");
  if (k8s) {
    if (count < 1) throw OptionError("shard_count", ": JOB_COMPLETION_INDEX is set: give the job's completions");
    return Parse(std::string(k8s) + "/" + std::to_string(count));
  }
  return {};
}

bool Shard::Contains(const std::string& stem) const {
  return count <= 1 || HashString(stem) % static_cast<uint64_t>(count) == static_cast<uint64_t>(index);
}

std::string Shard::Suffix() const {
  if (count <= 1) return "";
  char s[48];
  std::snprintf(s, sizeof s, "-shard-%05d-of-%05d", index, count);
  return s;
}

std::string Shard::TarPrefix() const { return count > 1 ? Suffix().substr(1) + "-" : "shard-"; }

}  // namespace fa
