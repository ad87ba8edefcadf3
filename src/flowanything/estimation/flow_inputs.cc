#include "flowanything/estimation/flow_inputs.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "flowanything/estimation/cv_flow.h"
#include "flowanything/util/error.h"
#include "flowanything/util/path.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

std::vector<fs::path> Images(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw FileError(dir, "not a folder");
  std::vector<fs::path> v;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file(ec) && IsImagePath(e.path().string())) v.push_back(e.path());
  std::sort(v.begin(), v.end());
  return v;
}

}  // namespace

std::vector<FlowPairInput> PairsFromFolders(const std::string& dir1, const std::string& dir2) {
  std::map<std::string, fs::path> second;
  for (const fs::path& p : Images(dir2)) second[p.filename().string()] = p;
  std::vector<FlowPairInput> out;
  for (const fs::path& p : Images(dir1)) {
    const auto f = second.find(p.filename().string());
    if (f != second.end()) out.push_back({p.stem().string(), p.string(), f->second.string()});
  }
  if (out.empty()) throw FileError(dir1, "no image has a file of the same name in " + dir2);
  return out;
}

std::vector<FlowPairInput> PairsFromList(const std::string& list) {
  std::ifstream f(list);
  if (!f) throw FileError(list, "cannot open");
  std::vector<FlowPairInput> out;
  std::string line;
  int n = 0;
  while (std::getline(f, line)) {
    ++n;
    if (line.empty() || line[0] == '#' || line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ss(line);
    std::string a, b, rest;
    if (!(ss >> a >> b) || (ss >> rest)) throw FileError(list, "line " + std::to_string(n) + ": expected two image paths");
    out.push_back({fs::path(a).stem().string(), a, b});
  }
  if (out.empty()) throw FileError(list, "lists no pairs");
  // Stems must be unique: they name the outputs.
  std::map<std::string, int> seen;
  for (FlowPairInput& p : out)
    if (seen[p.name]++) p.name.append("_").append(std::to_string(seen[p.name] - 1));
  return out;
}

std::vector<FlowPairInput> PairsFromFrames(const std::string& dir) {
  const std::vector<fs::path> v = Images(dir);
  if (v.size() < 2) throw FileError(dir, "needs at least two images for consecutive frames");
  std::vector<FlowPairInput> out;
  for (size_t i = 0; i + 1 < v.size(); ++i) out.push_back({v[i].stem().string(), v[i].string(), v[i + 1].string()});
  return out;
}

std::vector<FlowPairInput> PairsFromVideo(const std::string& path, std::vector<cv::Mat>* frames) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw FileError(path, "no such video file");
  std::string why, error;
  const CvFlowPluginApi* api = CvFlowPlugin(&why);
  if (!api) throw FileError(path, "reading videos needs OpenCV's videoio: " + why);
  frames->clear();
  if (!api->read_video(path, frames, 100000, &error)) throw FileError(path, FirstLine(error));
  if (frames->size() < 2) throw FileError(path, "has fewer than two frames");
  std::vector<FlowPairInput> out;
  for (size_t i = 0; i + 1 < frames->size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%06zu", i);
    out.push_back({name, "", "", static_cast<int>(i), static_cast<int>(i + 1)});
  }
  return out;
}

}  // namespace fa
