#include "flowanything/dataset/merge.h"

#include <cstdio>
#include <filesystem>
#include <map>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/layout.h"
#include "flowanything/dataset/manifest_record.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {

MergeResult MergeShardManifests(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw FileError(dir, "no such folder");
  // manifest-shard-IIIII-of-NNNNN.jsonl
  std::map<int, std::map<int, std::string>> by_count;  // n -> i -> file
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    int i = 0, n = 0;
    const std::string name = e.path().filename().string();
    if (std::sscanf(name.c_str(), "manifest-shard-%d-of-%d", &i, &n) != 2 || n < 1 || i < 0 || i >= n) continue;
    char canonical[64];
    std::snprintf(canonical, sizeof canonical, "manifest-shard-%05d-of-%05d.jsonl", i, n);
    if (name == canonical) by_count[n][i] = e.path().string();  // not backups or look-alikes
  }
  if (by_count.empty()) throw FileError(dir, "holds no shard manifests (manifest-shard-*-of-*.jsonl)");
  if (by_count.size() > 1) throw FileError(dir, "holds manifests of runs with different shard counts");
  const int n = by_count.begin()->first;
  const auto& shards = by_count.begin()->second;
  std::string missing;
  for (int i = 0; i < n; ++i)
    if (!shards.count(i)) missing += (missing.empty() ? "" : ", ") + std::to_string(i);
  if (!missing.empty())
    throw FileError(dir, "missing shard(s) " + missing + " of " + std::to_string(n) + " (rerun them: shard i/" +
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
  const std::string dst = dir + "/" + ManifestFileName("");
  JsonLinesFile(dst, merged);
  return {lines.size(), n, dst};
}


}  // namespace fa
