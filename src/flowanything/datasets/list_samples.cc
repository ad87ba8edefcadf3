#include "flowanything/datasets/list_samples.h"

#include <filesystem>

#include "flowanything/datasets/listers.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

using Lister = std::vector<SampleRef> (*)(const std::string& root, std::vector<std::string>* notes);

struct KindEntry {
  const char* name;
  const char* layout;  // what a folder of this kind holds, for messages
  Lister list;         // its samples, in the official order
};

constexpr const char* kGeneratedLayout = "a dataset made by flowanything generate (manifest.jsonl)";
constexpr const char* kThingsLayout =
    "FlyingThings3D (frames_cleanpass|frames_finalpass/TRAIN/*/*/left/*.png, optical_flow/TRAIN/*/*/into_future|into_past/left/*.pfm)";
constexpr const char* kSintelLayout = "MPI-Sintel (training/clean|final/SCENE/frame_NNNN.png, training/flow/SCENE/frame_NNNN.flo)";

using Notes = std::vector<std::string>*;

const KindEntry kKinds[] = {
    {"fa", kGeneratedLayout, [](const std::string& r, Notes) { return ListGenerated(r); }},
    {"generated", kGeneratedLayout, [](const std::string& r, Notes) { return ListGenerated(r); }},
    {"chairs", "FlyingChairs (data/NNNNN_img1.ppm, NNNNN_img2.ppm, NNNNN_flow.flo)",
     [](const std::string& r, Notes n) { return ListChairs(r, n); }},
    {"things", kThingsLayout, [](const std::string& r, Notes) { return ListThings(r, true, true); }},
    {"things-clean", kThingsLayout, [](const std::string& r, Notes) { return ListThings(r, true, false); }},
    {"sintel", kSintelLayout, [](const std::string& r, Notes) { return ListSintel(r, true, true); }},
    {"sintel-clean", kSintelLayout, [](const std::string& r, Notes) { return ListSintel(r, true, false); }},
    {"sintel-final", kSintelLayout, [](const std::string& r, Notes) { return ListSintel(r, false, true); }},
    {"kitti", "KITTI 2015 (training/image_2/*_10.png, *_11.png, training/flow_occ/*_10.png)",
     [](const std::string& r, Notes) { return ListKitti(r); }},
    {"hd1k", "HD1K (hd1k_input/image_2/SSSSSS_NNNN.png, hd1k_flow_gt/flow_occ/SSSSSS_NNNN.png)",
     [](const std::string& r, Notes) { return ListHd1k(r); }},
    {"spring", "Spring (train/SCENE/frame_left|right/*.png, flow_FW|BW_left|right/*.flo5)",
     [](const std::string& r, Notes) { return ListSpring(r); }},
    {"middlebury", "Middlebury (other-data/SCENE/frame10.png, other-gt-flow/SCENE/flow10.flo)",
     [](const std::string& r, Notes) { return ListMiddlebury(r); }},
};

const KindEntry* Find(const std::string& kind) {
  for (const KindEntry& k : kKinds)
    if (kind == k.name) return &k;
  return nullptr;
}

}  // namespace

bool IsDatasetKind(const std::string& kind) { return Find(kind) != nullptr; }

const char* DatasetKindList() {
  static const std::string list = [] {
    std::string s;
    for (const KindEntry& k : kKinds) {
      if (!s.empty()) s += ", ";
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
  const KindEntry* entry = Find(kind);
  if (!entry) throw OptionError("data", ": unknown kind '" + kind + "' (" + DatasetKindList() + ")");
  std::error_code ec;
  if (!std::filesystem::is_directory(root, ec)) throw FileError(root, "not a folder (data kind " + kind + ")");
  std::vector<SampleRef> v = entry->list(root, notes);
  if (v.empty()) throw FileError(root, std::string("holds no samples laid out as ") + entry->layout);
  for (SampleRef& s : v) s.dataset = kind;
  return v;
}

}  // namespace fa
