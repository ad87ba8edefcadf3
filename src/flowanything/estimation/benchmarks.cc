#include "flowanything/estimation/benchmarks.h"

#include <algorithm>
#include <filesystem>

#include <map>

#include "flowanything/dataset/dataset_reader.h"
#include "flowanything/dataset/layout.h"
#include "flowanything/datasets/benchmark_pairs.h"
#include "flowanything/io/dir_list.h"
#include "flowanything/io/file.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/util/enum_names.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

// Sintel and KITTI: the lister training uses too (datasets/benchmark_pairs.h).
std::vector<BenchmarkPair> Sintel(const std::string& root, const std::string& pass) {
  if (pass != "clean" && pass != "final") throw OptionError("pass", ": '" + pass + "' (clean, final)");
  std::vector<BenchmarkPair> out;
  for (const FlowPairFiles& p : ListSintelPairs(root, pass))
    out.push_back({p.scene + "/" + p.frame, p.img1, p.img2, p.flow, "", p.occ, ""});
  return out;
}

std::vector<BenchmarkPair> Kitti(const std::string& root) {
  std::vector<BenchmarkPair> out;
  for (const FlowPairFiles& p : ListKittiPairs(root)) out.push_back({p.frame, p.img1, p.img2, p.flow, "", "", p.noc});
  return out;
}

std::vector<BenchmarkPair> Middlebury(const fs::path& root) {
  std::vector<BenchmarkPair> out;
  for (const fs::path& scene : SortedDirs(root / "other-gt-flow")) {
    const std::string s = scene.filename().string();
    const fs::path gt = scene / "flow10.flo";
    const fs::path i1 = root / "other-data" / s / "frame10.png", i2 = root / "other-data" / s / "frame11.png";
    if (PathExists(gt) && PathExists(i1) && PathExists(i2)) out.push_back({s, i1.string(), i2.string(), gt.string(), "", "", ""});
  }
  return out;
}

std::vector<BenchmarkPair> Generated(const std::string& root, const std::string& scratch) {
  std::vector<BenchmarkPair> out;
  std::string tar_name;
  std::map<std::string, std::vector<unsigned char>> members;  // of the tar last read
  for (const ManifestLine& l : ReadManifest(root)) {
    const std::string where = root + "/manifest.jsonl: line " + std::to_string(l.line_number);
    const bool tar = !l.record.shard.empty();
    if (tar && l.record.shard != tar_name) {  // webdataset: the sample's members, from its tar
      if (scratch.empty()) throw Error(where + ": webdataset samples need a folder to extract into");
      members.clear();
      for (auto& [name, data] : ReadTar(ResolveInside(root, l.record.shard, where))) members[name] = std::move(data);
      tar_name = l.record.shard;
    }
    auto file = [&](const char* role) -> std::string {
      const auto f = l.record.files.find(role);
      if (f == l.record.files.end()) return "";
      if (!tar) return ResolveInside(root, f->second, where);
      const auto m = members.find(f->second);
      if (m == members.end()) throw Error(where + ": " + l.record.shard + " has no member " + f->second);
      const std::string path = scratch + "/" + f->second;
      if (f->second.find('/') != std::string::npos) throw Error(where + ": bad member name " + f->second);
      WriteFileBytes(path, m->second);
      return path;
    };
    out.push_back({l.id, file("img1"), file("img2"), file("flow"), file("valid"), file("occ"), ""});
    if (out.back().img1.empty() || out.back().img2.empty() || out.back().gt.empty())
      throw Error(where + ": the sample lacks img1, img2 or flow");
  }
  return out;
}

}  // namespace

BenchmarkKind ParseBenchmarkKind(const std::string& name) {
  static constexpr EnumName<BenchmarkKind> kNames[] = {{BenchmarkKind::kSintel, "sintel"},
                                                       {BenchmarkKind::kKitti, "kitti"},
                                                       {BenchmarkKind::kMiddlebury, "middlebury"},
                                                       {BenchmarkKind::kGenerated, "generated"}};
  return EnumFromName(kNames, name, "benchmark", "benchmark");
}

std::vector<BenchmarkPair> ListBenchmark(BenchmarkKind kind, const std::string& root, const std::string& pass,
                                         const std::string& scratch) {
  std::error_code ec;
  if (!fs::is_directory(root, ec)) throw FileError(root, "not a folder");
  std::vector<BenchmarkPair> v;
  const char* layout = "";
  switch (kind) {
    case BenchmarkKind::kSintel: v = Sintel(root, pass); layout = "MPI-Sintel (training/PASS/SCENE/*.png, training/flow/SCENE/*.flo)"; break;
    case BenchmarkKind::kKitti: v = Kitti(root); layout = "KITTI 2015 (training/image_2, training/flow_occ)"; break;
    case BenchmarkKind::kMiddlebury: v = Middlebury(root); layout = "Middlebury (other-data/SCENE/frame10.png, other-gt-flow/SCENE/flow10.flo)"; break;
    case BenchmarkKind::kGenerated: v = Generated(root, scratch); layout = "a generated dataset"; break;
  }
  if (v.empty()) throw FileError(root, std::string("holds no pairs laid out as ") + layout);
  return v;
}

}  // namespace fa
