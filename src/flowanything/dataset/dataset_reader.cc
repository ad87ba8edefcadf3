#include "flowanything/dataset/dataset_reader.h"

#include <filesystem>
#include <fstream>
#include <set>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/layout.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/image_io.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

std::string SizeText(const cv::Size& s) { return std::to_string(s.width) + "x" + std::to_string(s.height); }

LoadedSample LoadFiles(const std::string& id, const std::string& img1, const std::string& img2, const std::string& flow,
                       const std::string& valid, const std::string& occ, const std::string& hole) {
  LoadedSample s;
  s.id = id;
  s.img1 = ReadPhoto(img1);
  s.img2 = ReadPhoto(img2);
  FlowField f = ReadFlowFile(flow);
  s.flow = f.flow;
  s.valid = valid.empty() ? f.valid : (ReadMaskFile(valid) & f.valid);
  s.occ = occ.empty() ? cv::Mat1b(s.img1.size(), uchar(0)) : ReadMaskFile(occ);
  s.hole = hole.empty() ? cv::Mat1b(s.img1.size(), uchar(0)) : ReadMaskFile(hole);
  const cv::Size size = s.img1.size();
  auto check = [&](const std::string& path, const cv::Size& other) {
    if (other != size)
      throw FileError(path, "is " + SizeText(other) + " but " + img1 + " is " + SizeText(size));
  };
  check(img2, s.img2.size());
  check(flow, s.flow.size());
  if (!valid.empty()) check(valid, s.valid.size());
  if (!occ.empty()) check(occ, s.occ.size());
  if (!hole.empty()) check(hole, s.hole.size());
  return s;
}

}  // namespace

std::vector<ManifestLine> ReadManifest(const std::string& dataset_dir) {
  const std::string path = dataset_dir + "/" + ManifestFileName("");
  std::error_code ec;
  if (!fs::is_directory(dataset_dir, ec)) throw FileError(dataset_dir, "not a folder (expected a dataset made by flowanything generate)");
  if (!fs::exists(path, ec)) throw FileError(path, "no such file (is this a dataset made by flowanything generate?)");
  std::vector<ManifestLine> lines;
  std::set<std::string> ids;
  for (JsonLine& l : ReadJsonLines(path, JsonLinesMode::kStrict)) {
    ManifestLine line;
    line.line_number = l.number;
    line.record = ManifestRecord::FromJson(l.value, path + ": line " + std::to_string(l.number));
    line.id = line.record.id;
    line.json = std::move(l.value);
    if (!ids.insert(line.id).second) throw FileError(path, "line " + std::to_string(l.number) + " repeats id '" + line.id + "'");
    lines.push_back(std::move(line));
  }
  if (lines.empty()) throw FileError(path, "manifest has no samples");
  return lines;
}

std::string ResolveInside(const std::string& dir, const std::string& rel, const std::string& where) {
  const fs::path p(rel);
  if (rel.empty() || p.is_absolute()) throw Error(where + ": path '" + rel + "' must be relative to the dataset folder");
  for (const fs::path& part : p)
    if (part == "..") throw Error(where + ": path '" + rel + "' leads outside the dataset folder");
  const std::string joined = dir + "/" + rel;
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(dir, ec);
  const fs::path real = fs::weakly_canonical(joined, ec);
  if (ec) return joined;  // unresolvable: reading it gives the file's own error
  auto b = base.begin(), r = real.begin();
  for (; b != base.end(); ++b, ++r)
    if (r == real.end() || *b != *r) throw Error(where + ": path '" + rel + "' resolves outside the dataset folder");
  return joined;
}

LoadedSample LoadSample(const std::string& dataset_dir, const ManifestLine& line) {
  const std::string where = dataset_dir + "/" + ManifestFileName("") + ": line " + std::to_string(line.line_number);
  auto file = [&](const char* role, bool required) -> std::string {
    const auto f = line.record.files.find(role);
    if (f == line.record.files.end()) {
      if (required) throw Error(where + " (" + line.id + ") names no '" + role + "' file");
      return "";
    }
    return ResolveInside(dataset_dir, f->second, where + " (" + line.id + ")");
  };
  LoadedSample s = LoadFiles(line.id, file("img1", true), file("img2", true), file("flow", true), file("valid", false),
                             file("occ", false), file("hole", false));
  if (line.record.width > 0 && line.record.height > 0) {
    const cv::Size want(line.record.width, line.record.height);
    if (want != s.img1.size())
      throw FileError(file("img1", true), "is " + SizeText(s.img1.size()) + " but the manifest says " + SizeText(want));
  }
  return s;
}

LoadedSample LoadSampleFolder(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw FileError(dir, "not a sample folder");
  auto opt = [&](const std::string& name) { return fs::exists(dir + "/" + name, ec) ? dir + "/" + name : std::string(); };
  std::string flow = opt("flow.flo");
  if (flow.empty()) flow = opt("flow.png");
  if (flow.empty()) throw FileError(dir, "sample folder has neither flow.flo nor flow.png");
  fs::path name(dir);
  if (name.filename().empty()) name = name.parent_path();
  return LoadFiles(name.filename().string(), dir + "/img1.png", dir + "/img2.png", flow, opt("valid.png"),
                   opt("occ.png"), opt("hole.png"));
}

}  // namespace fa
