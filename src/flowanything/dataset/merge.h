#pragma once
// Joining the per-shard manifests of a sharded run (`generate --shard i/n`) into one
// manifest.jsonl: every shard must be there, no sample may appear twice. Used by `merge`.
#include <string>

namespace fa {

struct MergeResult {
  size_t samples = 0;
  int shards = 0;
  std::string manifest;  // the path written
};

// Reads DIR/manifest-shard-IIIII-of-NNNNN.jsonl (all i < n, one n) and writes DIR/manifest.jsonl
// sorted by sample id, atomically. Throws fa::Error naming the folder or file: no shard manifests,
// several shard counts, a missing shard, a duplicate sample, a bad line.
MergeResult MergeShardManifests(const std::string& dir);

}  // namespace fa
