#include "flowanything/controllers/run_plan.h"

#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/io/file.h"
#include "flowanything/util/error.h"
#include "flowanything/util/rng.h"

namespace fs = std::filesystem;

namespace fa {

std::string RunPlan::TarName(long tar) const {
  char n[32];
  std::snprintf(n, sizeof n, "%06ld.tar", tar);
  return tar_prefix + n;
}

bool IsRunTar(const std::string& prefix, const std::string& name) {
  if (!name.starts_with(prefix) || name.size() < prefix.size() + 10) return false;
  for (size_t i = prefix.size(); i < prefix.size() + 6; ++i)
    if (!std::isdigit(static_cast<unsigned char>(name[i]))) return false;
  const std::string rest = name.substr(prefix.size() + 6);
  return rest == ".tar" || rest == PartialPath(".tar");
}

RunPlan MakeRunPlan(const std::vector<InputItem>& inputs, const PlanOptions& o, const DiskState& disk) {
  RunPlan plan;
  plan.pairs_per_image = std::max(1, o.pairs_per_image);
  plan.tar_shard_size = std::max(1, o.tar_shard_size);
  plan.tar_prefix = o.shard.TarPrefix();
  for (const InputItem& it : inputs)
    if (o.shard.Contains(it.stem)) plan.items.push_back(it);
  plan.total = static_cast<long>(plan.items.size()) * plan.pairs_per_image;
  const bool tar = o.layout == Layout::kWebDataset;

  std::set<std::string> complete_tars;
  for (const DiskEntry& e : disk.entries) {
    const std::string name = fs::path(e.path).filename().string();
    if (tar && IsRunTar(plan.tar_prefix, name)) {
      // A fresh start removes this shard's old tars; a resume only unfinished ones.
      if (!o.resume || IsPartialName(name))
        plan.debris.push_back(e.path);
      else if (e.path == name)
        complete_tars.insert(name);
    }
  }
  // Debris of interrupted samples of this shard: anything of theirs not recorded in the manifest.
  if (!tar && o.resume) {
    std::set<std::string> mine;
    for (const InputItem& it : plan.items)
      for (int p = 0; p < plan.pairs_per_image; ++p) mine.insert(SampleId(it.stem, p));
    std::vector<std::string> removed_dirs;
    for (const DiskEntry& e : disk.entries) {
      bool inside_removed = false;
      for (const std::string& d : removed_dirs) inside_removed |= e.path.starts_with(d + "/");
      if (inside_removed) continue;
      const std::string name = fs::path(e.path).filename().string();
      const bool partial = IsPartialName(name);
      const std::string id = DatasetLayout::SampleIdOfName(name);
      if (mine.count(id) && (partial || !disk.done_ids.count(id))) {
        plan.debris.push_back(e.path);
        if (e.directory) removed_dirs.push_back(e.path);
      }
    }
  }
  // A complete tar must hold exactly the samples its ordinals name now (the input list must not
  // have changed); one with lines missing from the manifest has them recovered from its members.
  auto tar_done = [&](long t) { return complete_tars.count(plan.TarName(t)) > 0; };
  if (tar && o.resume) {
    for (long t = 0; t < plan.Tars(); ++t) {
      if (!tar_done(t)) continue;
      bool missing = false;
      for (long ord = t * plan.tar_shard_size; ord < std::min(plan.total, (t + 1) * plan.tar_shard_size); ++ord) {
        const std::string id = SampleId(plan.items[ord / plan.pairs_per_image].stem, static_cast<int>(ord % plan.pairs_per_image));
        const auto f = disk.tar_of_id.find(id);
        if (f != disk.tar_of_id.end() && f->second != plan.TarName(t))
          throw Error("the input list changed since this webdataset run started (" + id + " is in " + f->second +
                      ", expected " + plan.TarName(t) + "); " + FieldRef("overwrite") + " starts a new run");
        missing |= f == disk.tar_of_id.end();
      }
      if (missing) plan.tars_to_recover.push_back(t);
    }
  }
  // The to-do list.
  for (size_t i = 0; i < plan.items.size(); ++i) {
    RunPlan::Todo t{i, {}};
    for (int p = 0; p < plan.pairs_per_image; ++p) {
      const bool done = tar ? o.resume && tar_done(plan.Ordinal(i, p) / plan.tar_shard_size)
                            : o.resume && disk.done_ids.count(SampleId(plan.items[i].stem, p)) > 0;
      if (done)
        ++plan.skipped;
      else
        t.pairs.push_back(p);
    }
    if (!t.pairs.empty()) plan.todo.push_back(std::move(t));
  }
  // Failures of inputs that are retried go; those of inputs that are not (in a tar shard that was
  // completed without them) stay, and still count.
  if (o.resume) {
    std::set<std::string> retried;
    // As failures.jsonl holds them: names that are not UTF-8 escaped (JsonLineText).
    for (const RunPlan::Todo& t : plan.todo) retried.insert(EscapeNonUtf8(plan.items[t.index].image));
    for (const nlohmann::json& f : disk.failures)
      if (f.is_object() && f.contains("path") && f["path"].is_string() && !retried.count(f["path"].get<std::string>()))
        plan.kept_failures.push_back(f);
  }
  return plan;
}

DiskState ScanRunFolder(const std::string& out, const Shard& shard) {
  DiskState d;
  std::error_code ec;
  const std::string manifest = out + "/" + ManifestFileName(shard.Suffix());
  if (fs::exists(manifest, ec))
    for (const JsonLine& l : ReadJsonLines(manifest, JsonLinesMode::kLenient)) {
      if (!l.value.is_object() || !l.value.contains("id") || !l.value["id"].is_string())
        throw FileError(manifest, "line " + std::to_string(l.number) + " has no string \"id\"");
      const std::string id = l.value["id"].get<std::string>();
      d.done_ids.insert(id);
      if (l.value.contains("shard") && l.value["shard"].is_string()) d.tar_of_id[id] = l.value["shard"].get<std::string>();
    }
  const std::string failures = out + "/" + FailuresFileName(shard.Suffix());
  if (fs::exists(failures, ec))
    for (const JsonLine& l : ReadJsonLines(failures, JsonLinesMode::kLenient)) d.failures.push_back(l.value);
  for (auto e = fs::recursive_directory_iterator(out, fs::directory_options::skip_permission_denied, ec);
       !ec && e != fs::recursive_directory_iterator(); e.increment(ec)) {
    std::error_code tec;
    d.entries.push_back({fs::relative(e->path(), out, tec).string(), e->is_directory(tec)});
  }
  return d;
}

}  // namespace fa
