#include "flowanything/datasets/benchmark_pairs.h"

#include <filesystem>

#include "flowanything/io/dir_list.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

// ROOT/training when there is one, else ROOT.
fs::path TrainingFolder(const std::string& root) {
  std::error_code ec;
  return fs::is_directory(fs::path(root) / "training", ec) ? fs::path(root) / "training" : fs::path(root);
}

}  // namespace

std::vector<FlowPairFiles> ListSintelPairs(const std::string& root_in, const std::string& pass) {
  const fs::path root = TrainingFolder(root_in);
  std::vector<FlowPairFiles> out;
  for (const fs::path& scene : SortedDirs(root / pass)) {
    const std::vector<fs::path> frames = SortedFiles(scene, ".png");
    const std::string s = scene.filename().string();
    for (size_t i = 0; i + 1 < frames.size(); ++i) {
      const std::string f = frames[i].stem().string();
      const fs::path gt = root / "flow" / s / (f + ".flo");
      if (!PathExists(gt)) throw FileError(gt.string(), "missing (the flow of " + frames[i].string() + ")");
      const fs::path occ = root / "occlusions" / s / (f + ".png");
      out.push_back({s, f, frames[i].string(), frames[i + 1].string(), gt.string(), PathExists(occ) ? occ.string() : "", ""});
    }
  }
  return out;
}

std::vector<FlowPairFiles> ListKittiPairs(const std::string& root_in) {
  const fs::path root = TrainingFolder(root_in);
  std::vector<FlowPairFiles> out;
  for (const fs::path& gt : SortedFiles(root / "flow_occ", "_10.png")) {
    const std::string stem = gt.stem().string();  // NNNNNN_10
    const std::string id = stem.substr(0, stem.size() - 3);
    const fs::path i1 = root / "image_2" / (id + "_10.png"), i2 = root / "image_2" / (id + "_11.png");
    if (!PathExists(i1) || !PathExists(i2)) throw FileError(i1.string(), "missing (the image_2 pair of " + gt.string() + ")");
    const fs::path noc = root / "flow_noc" / (id + "_10.png");
    out.push_back({"", stem, i1.string(), i2.string(), gt.string(), "", PathExists(noc) ? noc.string() : ""});
  }
  return out;
}

}  // namespace fa
