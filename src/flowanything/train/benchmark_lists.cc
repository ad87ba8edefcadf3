// Listers of the public training datasets, following RAFT's / SEA-RAFT's core/datasets.py.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "flowanything/datasets/benchmark_pairs.h"
#include "flowanything/io/dir_list.h"
#include "flowanything/train/dataset_lists.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa::train {
namespace {

bool IsDir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}

FileRef Ref(const fs::path& p) { return FileRef{p.string(), -1, 0, ""}; }

SampleRef Sample(std::string name, const std::string& dataset, const fs::path& i1, const fs::path& i2,
                 const fs::path& flow, bool sparse = false) {
  SampleRef s;
  s.name = std::move(name);
  s.dataset = dataset;
  s.img1 = Ref(i1);
  s.img2 = Ref(i2);
  s.flow = Ref(flow);
  s.sparse = sparse;
  return s;
}

fs::path Sub(const fs::path& root, const char* sub) { return IsDir(root / sub) ? root / sub : root; }

std::vector<int> ReadSplit(const fs::path& path) {
  std::ifstream f(path);
  if (!f) throw FileError(path.string(), "cannot read");
  std::vector<int> v;
  std::string line;
  int n = 0;
  while (std::getline(f, line)) {
    ++n;
    std::istringstream in(line);
    int x;
    if (in >> x) v.push_back(x);
    else if (line.find_first_not_of(" \t\r") != std::string::npos)
      throw FileError(path.string(), "line " + std::to_string(n) + " is not an integer");
  }
  return v;
}

}  // namespace

std::vector<SampleRef> ListChairs(const std::string& root_in, std::vector<std::string>* notes) {
  fs::path root(root_in);
  if (root.has_parent_path() && root.filename().empty()) root = root.parent_path();  // "x/data/" -> "x/data"
  const fs::path data = IsDir(root / "data") ? root / "data" : root;
  // The split under RAFT's name (its repository's chairs_split.txt) or under the download's
  // (FlyingChairs_release/FlyingChairs_train_val.txt): the same 22,872 lines of 1 (train) / 2 (val).
  fs::path split_path;
  for (const fs::path& dir : {root, data, data.parent_path()})
    for (const char* name : {"chairs_split.txt", "FlyingChairs_train_val.txt"})
      if (split_path.empty() && PathExists(dir / name)) split_path = dir / name;
  const std::vector<int> split = split_path.empty() ? std::vector<int>{} : ReadSplit(split_path);
  const std::vector<fs::path> flows = SortedFiles(data, "_flow.flo");
  if (!split_path.empty() && split.size() != flows.size())
    throw FileError(data.string(), "holds " + std::to_string(flows.size()) + " flows but " + split_path.string() +
                                       " has " + std::to_string(split.size()) + " lines");
  if (split_path.empty() && !flows.empty() && notes)
    notes->push_back("chairs:" + root_in + ": no split file (FlyingChairs_train_val.txt or chairs_split.txt in " +
                     data.parent_path().string() + " or " + data.string() + "), so all " + std::to_string(flows.size()) +
                     " pairs are used, the validation pairs included");
  std::vector<SampleRef> out;
  for (size_t i = 0; i < flows.size(); ++i) {
    if (!split.empty() && split[i] != 1) continue;  // 1 = training, 2 = validation
    const std::string name = flows[i].filename().string();
    const std::string id = name.substr(0, name.size() - std::string("_flow.flo").size());
    out.push_back(Sample("chairs/" + id, "chairs", data / (id + "_img1.ppm"), data / (id + "_img2.ppm"), flows[i]));
  }
  return out;
}

std::vector<SampleRef> ListThings(const std::string& root_in, bool clean, bool final_pass) {
  const fs::path root(root_in);
  std::vector<SampleRef> out;
  std::vector<std::string> passes;
  if (clean) passes.push_back("frames_cleanpass");
  if (final_pass) passes.push_back("frames_finalpass");
  const std::string kind = final_pass ? "things" : "things-clean";
  for (const std::string& pass : passes)
    for (const std::string direction : {"into_future", "into_past"})
      for (const fs::path& letter : SortedDirs(root / pass / "TRAIN"))
        for (const fs::path& seq : SortedDirs(letter)) {
          const fs::path rel = fs::path(letter.filename()) / seq.filename();
          const std::vector<fs::path> images = SortedFiles(seq / "left", ".png");
          const std::vector<fs::path> flows = SortedFiles(root / "optical_flow" / "TRAIN" / rel / direction / "left", ".pfm");
          const size_t n = std::min(images.size(), flows.size());
          for (size_t i = 0; i + 1 < n; ++i) {
            const bool future = direction == "into_future";
            const size_t a = future ? i : i + 1, b = future ? i + 1 : i;
            out.push_back(Sample("things/" + pass + "/" + rel.string() + "/" + direction + "/" + images[a].stem().string(),
                                 kind, images[a], images[b], flows[a]));
          }
        }
  return out;
}

// Sintel and KITTI: the lister evaluation uses too (datasets/benchmark_pairs.h).
std::vector<SampleRef> ListSintel(const std::string& root, bool clean, bool final_pass) {
  std::vector<SampleRef> out;
  std::vector<std::string> passes;
  if (clean) passes.push_back("clean");
  if (final_pass) passes.push_back("final");
  const std::string kind = clean && final_pass ? "sintel" : clean ? "sintel-clean" : "sintel-final";
  for (const std::string& pass : passes)
    for (const FlowPairFiles& p : ListSintelPairs(root, pass))
      out.push_back(Sample("sintel/" + pass + "/" + p.scene + "/" + p.frame, kind, p.img1, p.img2, p.flow));
  return out;
}

std::vector<SampleRef> ListKitti(const std::string& root) {
  std::vector<SampleRef> out;
  for (const FlowPairFiles& p : ListKittiPairs(root)) out.push_back(Sample("kitti/" + p.frame, "kitti", p.img1, p.img2, p.flow, true));
  return out;
}

std::vector<SampleRef> ListHd1k(const std::string& root_in) {
  const fs::path root(root_in);
  std::vector<SampleRef> out;
  const std::vector<fs::path> all_flows = SortedFiles(root / "hd1k_flow_gt" / "flow_occ", ".png");
  const std::vector<fs::path> all_images = SortedFiles(root / "hd1k_input" / "image_2", ".png");
  for (int seq = 0;; ++seq) {
    char prefix[16];
    std::snprintf(prefix, sizeof prefix, "%06d_", seq);
    auto of_seq = [&](const std::vector<fs::path>& v) {
      std::vector<fs::path> r;
      for (const fs::path& p : v)
        if (p.filename().string().rfind(prefix, 0) == 0) r.push_back(p);
      return r;
    };
    const std::vector<fs::path> flows = of_seq(all_flows), images = of_seq(all_images);
    if (flows.empty()) break;
    for (size_t i = 0; i + 1 < flows.size(); ++i) {
      if (i + 1 >= images.size()) throw FileError(flows[i].string(), "has no image pair in hd1k_input/image_2");
      out.push_back(Sample("hd1k/" + flows[i].stem().string(), "hd1k", images[i], images[i + 1], flows[i], true));
    }
  }
  return out;
}

std::vector<SampleRef> ListSpring(const std::string& root_in) {
  const fs::path root = Sub(fs::path(root_in), "train");
  std::vector<SampleRef> out;
  auto flow_path = [&](const fs::path& scene, const char* dir, const std::string& cam, size_t frame) {
    char name[64];
    std::snprintf(name, sizeof name, "flow_%s_%s_%04zu.flo5", dir, cam.c_str(), frame);
    return scene / ("flow_" + std::string(dir) + "_" + cam) / name;
  };
  for (const fs::path& scene : SortedDirs(root))
    for (const std::string cam : {"left", "right"}) {
      const std::vector<fs::path> images = SortedFiles(scene / ("frame_" + cam), ".png");
      const std::string s = scene.filename().string();
      auto add = [&](const char* dir, size_t a, size_t b, size_t frame) {
        SampleRef r = Sample("spring/" + s + "/" + cam + "/" + dir + "/" + images[a].stem().string(), "spring", images[a],
                             images[b], flow_path(scene, dir, cam, frame));
        r.subsample = 2;
        out.push_back(std::move(r));
      };
      for (size_t frame = 1; frame < images.size(); ++frame) add("FW", frame - 1, frame, frame);
      for (size_t frame = images.size(); frame >= 2; --frame) add("BW", frame - 1, frame - 2, frame);
    }
  return out;
}

}  // namespace fa::train
