#include "flowanything/datasets/list_samples.h"

#include <filesystem>

#include "flowanything/datasets/listers.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

struct KindEntry {
  const char* name;
  const char* layout;  // what a folder of this kind holds, for messages
};

constexpr const char* kGeneratedLayout = "a dataset made by flowanything generate (manifest.jsonl)";
constexpr const char* kThingsLayout =
    "FlyingThings3D (frames_cleanpass|frames_finalpass/TRAIN/*/*/left/*.png, optical_flow/TRAIN/*/*/into_future|into_past/left/*.pfm)";
constexpr const char* kSintelLayout = "MPI-Sintel (training/clean|final/SCENE/frame_NNNN.png, training/flow/SCENE/frame_NNNN.flo)";

constexpr KindEntry kKinds[] = {
    {"fa", kGeneratedLayout},
    {"generated", kGeneratedLayout},
    {"chairs", "FlyingChairs (data/NNNNN_img1.ppm, NNNNN_img2.ppm, NNNNN_flow.flo)"},
    {"things", kThingsLayout},
    {"things-clean", kThingsLayout},
    {"sintel", kSintelLayout},
    {"sintel-clean", kSintelLayout},
    {"sintel-final", kSintelLayout},
    {"kitti", "KITTI 2015 (training/image_2/*_10.png, *_11.png, training/flow_occ/*_10.png)"},
    {"hd1k", "HD1K (hd1k_input/image_2/SSSSSS_NNNN.png, hd1k_flow_gt/flow_occ/SSSSSS_NNNN.png)"},
    {"spring", "Spring (train/SCENE/frame_left|right/*.png, flow_FW|BW_left|right/*.flo5)"},
    {"middlebury", "Middlebury (other-data/SCENE/frame10.png, other-gt-flow/SCENE/flow10.flo)"},
};

const KindEntry* Find(const std::string& kind) {
  for (const KindEntry& k : kKinds)
    if (kind == k.name) return &k;
  return nullptr;
}

std::vector<SampleRef> ListOfKind(const std::string& k, const std::string& root, std::vector<std::string>* notes) {
  if (k == "fa" || k == "generated") return ListGenerated(root);
  if (k == "chairs") return ListChairs(root, notes);
  if (k == "things") return ListThings(root, true, true);
  if (k == "things-clean") return ListThings(root, true, false);
  if (k == "sintel") return ListSintel(root, true, true);
  if (k == "sintel-clean") return ListSintel(root, true, false);
  if (k == "sintel-final") return ListSintel(root, false, true);
  if (k == "kitti") return ListKitti(root);
  if (k == "hd1k") return ListHd1k(root);
  if (k == "spring") return ListSpring(root);
  if (k == "middlebury") return ListMiddlebury(root);
  throw OptionError("data", ": unknown kind '" + k + "' (" + DatasetKindList() + ")");
}

}  // namespace

bool IsDatasetKind(const std::string& kind) { return Find(kind) != nullptr; }

const char* DatasetKindList() {
  static const std::string list = [] {
    std::string s;
    for (const KindEntry& k : kKinds) {
      if (!s.empty()) s += '|';
      s += k.name;
    }
    return s;
  }();
  return list.c_str();
}

const char* DatasetLayout(const std::string& kind) {
  const KindEntry* k = Find(kind);
  return k ? k->layout : "?";
}

std::vector<SampleRef> ListSamples(const std::string& kind, const std::string& root, std::vector<std::string>* notes) {
  if (!IsDatasetKind(kind)) throw OptionError("data", ": unknown kind '" + kind + "' (" + DatasetKindList() + ")");
  std::error_code ec;
  if (!std::filesystem::is_directory(root, ec)) throw FileError(root, "not a folder (data kind " + kind + ")");
  std::vector<SampleRef> v = ListOfKind(kind, root, notes);
  if (v.empty()) throw FileError(root, std::string("holds no samples laid out as ") + DatasetLayout(kind));
  for (SampleRef& s : v) s.dataset = kind;
  return v;
}

}  // namespace fa
