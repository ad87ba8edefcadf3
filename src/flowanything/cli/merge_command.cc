// `flowanything merge DIR`: joins the per-shard manifests of a sharded run into DIR/manifest.jsonl,
// checking that every shard is there and that no sample appears twice.
#include <cstdio>
#include <memory>

#include "flowanything/cli/commands.h"
#include "flowanything/dataset/merge.h"

namespace fa {
namespace {

struct MergeArgs {
  std::string dir;
};

int RunMerge(const MergeArgs& a) {
  const MergeResult r = MergeShardManifests(a.dir);
  std::printf("merged %zu samples from %d shards into %s\n", r.samples, r.shards, r.manifest.c_str());
  return 0;
}

}  // namespace

std::function<int()> AddMergeCommand(CLI::App& app) {
  auto args = std::make_shared<MergeArgs>();
  CLI::App* c = app.add_subcommand("merge", "Join the shard manifests of a sharded run (--shard i/n) into one manifest.jsonl");
  c->add_option("dir", args->dir, "The run's output folder")->required();
  return [args] { return RunMerge(*args); };
}

}  // namespace fa
