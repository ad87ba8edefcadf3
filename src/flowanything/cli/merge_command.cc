// `flowanything merge DIR`: joins the per-shard manifests of a sharded run into DIR/manifest.jsonl,
// checking that every shard is there and that no sample appears twice.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "flowanything/cli/commands.h"
#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/layout.h"
#include "flowanything/dataset/manifest_record.h"
#include "flowanything/io/file.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

struct MergeArgs {
  std::string dir;
};

int RunMerge(const MergeArgs& a) {
  std::error_code ec;
  if (!fs::is_directory(a.dir, ec)) throw FileError(a.dir, "no such folder");
  // manifest-shard-IIIII-of-NNNNN.jsonl
  std::map<int, std::map<int, std::string>> by_count;  // n -> i -> file
  for (const auto& e : fs::directory_iterator(a.dir, ec)) {
    int i = 0, n = 0;
    const std::string name = e.path().filename().string();
    if (std::sscanf(name.c_str(), "manifest-shard-%d-of-%d", &i, &n) != 2 || n < 1 || i < 0 || i >= n) continue;
    char canonical[64];
    std::snprintf(canonical, sizeof canonical, "manifest-shard-%05d-of-%05d.jsonl", i, n);
    if (name == canonical) by_count[n][i] = e.path().string();  // not backups or look-alikes
  }
  if (by_count.empty()) throw FileError(a.dir, "holds no shard manifests (manifest-shard-*-of-*.jsonl)");
  if (by_count.size() > 1) throw FileError(a.dir, "holds manifests of runs with different shard counts");
  const int n = by_count.begin()->first;
  const auto& shards = by_count.begin()->second;
  std::string missing;
  for (int i = 0; i < n; ++i)
    if (!shards.count(i)) missing += (missing.empty() ? "" : ", ") + std::to_string(i);
  if (!missing.empty())
    throw FileError(a.dir, "missing shard(s) " + missing + " of " + std::to_string(n) + " (rerun them with --shard i/" +
                               std::to_string(n) + ")");
  std::map<std::string, nlohmann::json> lines;  // id -> line, sorted by id
  std::map<std::string, int> shard_of;
  for (const auto& [i, path] : shards) {
    for (const JsonLine& l : ReadJsonLines(path, JsonLinesMode::kStrict)) {
      const std::string id = ManifestRecord::FromJson(l.value, path + ": line " + std::to_string(l.number)).id;
      if (lines.count(id))
        throw FileError(path, "sample " + id + " is also in shard " + std::to_string(shard_of[id]));
      lines[id] = l.value;
      shard_of[id] = i;
    }
  }
  std::vector<nlohmann::json> merged;
  for (auto& [id, line] : lines) merged.push_back(std::move(line));
  const std::string dst = a.dir + "/" + ManifestFileName("");
  JsonLinesFile(dst, merged);
  std::printf("merged %zu samples from %d shards into %s\n", lines.size(), n, dst.c_str());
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
