#include "flowanything/dataset/layout.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/io/file.h"
#include "flowanything/util/enum_names.h"
#include "flowanything/util/error.h"

namespace fa {

Layout ParseLayout(const std::string& s) { return EnumFromName(kLayoutNames, s, "layout", "layout"); }

const char* LayoutName(Layout layout) { return EnumToName(kLayoutNames, layout); }

FlowFormat ParseFlowFormat(const std::string& s) { return EnumFromName(kFlowFormatNames, s, "format", "format"); }

std::string SampleId(const std::string& stem, int pair) {
  char id[16];
  std::snprintf(id, sizeof id, "_%03d", pair);
  return stem + id;
}

std::string SampleStem(const std::string& path) { return EscapeNonUtf8(std::filesystem::path(path).stem().string()); }

std::string DatasetLayout::FlatFolder(const std::string& role) {
  if (role == "img1") return "image_1";
  if (role == "img2") return "image_2";
  if (role == "depth1") return "depth_1";
  if (role == "depth2") return "depth_2";
  return role;
}

std::string DatasetLayout::WebDatasetKey(const std::string& id) {
  std::string key = id;
  std::replace(key.begin(), key.end(), '.', '_');
  return key;
}

std::string DatasetLayout::RelPath(const std::string& id, const std::string& role, const std::string& ext) const {
  switch (layout_) {
    case Layout::kSamples: return id + "/" + role + ext;
    case Layout::kFlat: return FlatFolder(role) + "/" + id + ext;
    case Layout::kWebDataset: return WebDatasetKey(id) + "." + role + ext;
  }
  return {};
}

std::string DatasetLayout::SampleIdOfName(std::string name) {
  if (IsPartialName(name)) name.resize(name.size() - kPartialSuffix.size());  // io/file.h's temporaries
  for (const char* ext : {".png", ".flo", ".pfm"}) {
    const size_t n = std::strlen(ext);
    if (name.size() > n && name.compare(name.size() - n, n, ext) == 0) name.resize(name.size() - n);
  }
  return name;
}

}  // namespace fa
