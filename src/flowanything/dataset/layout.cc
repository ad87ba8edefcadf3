#include "flowanything/dataset/layout.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/util/error.h"

namespace fa {

Layout ParseLayout(const std::string& s) {
  if (s == "samples") return Layout::kSamples;
  if (s == "flat") return Layout::kFlat;
  if (s == "webdataset") return Layout::kWebDataset;
  throw OptionError("layout", ": unknown layout '" + s + "' (samples, flat, webdataset)");
}

const char* LayoutName(Layout layout) {
  switch (layout) {
    case Layout::kSamples: return "samples";
    case Layout::kFlat: return "flat";
    case Layout::kWebDataset: return "webdataset";
  }
  return "?";
}

FlowFormat ParseFlowFormat(const std::string& s) {
  if (s == "flo") return FlowFormat::kFlo;
  if (s == "kitti") return FlowFormat::kKitti;
  if (s == "both") return FlowFormat::kBoth;
  throw OptionError("format", ": unknown format '" + s + "' (flo, kitti, both)");
}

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
  for (const char* ext : {".partial", ".png", ".flo", ".pfm"}) {
    const size_t n = std::strlen(ext);
    if (name.size() > n && name.compare(name.size() - n, n, ext) == 0) name.resize(name.size() - n);
  }
  return name;
}

}  // namespace fa
