#include "flowanything/dataset/dataset_reader.h"

#include <filesystem>
#include <fstream>
#include <set>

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
  const std::string path = dataset_dir + "/manifest.jsonl";
  std::error_code ec;
  if (!fs::is_directory(dataset_dir, ec)) throw FileError(dataset_dir, "not a folder (expected a dataset made by flowanything generate)");
  if (!fs::exists(path, ec)) throw FileError(path, "no such file (is this a dataset made by flowanything generate?)");
  std::ifstream f(path);
  if (!f) throw FileError(path, "cannot open");
  std::vector<ManifestLine> lines;
  std::set<std::string> ids;
  std::string text;
  int n = 0;
  while (std::getline(f, text)) {
    ++n;
    if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
    ManifestLine line;
    line.line_number = n;
    try {
      line.json = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception&) {
      throw FileError(path, "line " + std::to_string(n) + " is not valid JSON");
    }
    if (!line.json.is_object() || !line.json.contains("id") || !line.json["id"].is_string() ||
        !line.json.contains("files") || !line.json["files"].is_object())
      throw FileError(path, "line " + std::to_string(n) + " lacks a string \"id\" or a \"files\" object");
    line.id = line.json["id"].get<std::string>();
    if (!ids.insert(line.id).second) throw FileError(path, "line " + std::to_string(n) + " repeats id '" + line.id + "'");
    lines.push_back(std::move(line));
  }
  if (lines.empty()) throw FileError(path, "manifest has no samples");
  return lines;
}

LoadedSample LoadSample(const std::string& dataset_dir, const ManifestLine& line) {
  const nlohmann::json& files = line.json["files"];
  auto file = [&](const char* role, bool required) -> std::string {
    if (!files.contains(role) || !files[role].is_string()) {
      if (required)
        throw FileError(dataset_dir + "/manifest.jsonl",
                        "line " + std::to_string(line.line_number) + " (" + line.id + ") names no '" + role + "' file");
      return "";
    }
    return dataset_dir + "/" + files[role].get<std::string>();
  };
  LoadedSample s = LoadFiles(line.id, file("img1", true), file("img2", true), file("flow", true), file("valid", false),
                             file("occ", false), file("hole", false));
  if (line.json.contains("width") && line.json.contains("height") && line.json["width"].is_number_integer() &&
      line.json["height"].is_number_integer()) {
    const cv::Size want(line.json["width"].get<int>(), line.json["height"].get<int>());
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
