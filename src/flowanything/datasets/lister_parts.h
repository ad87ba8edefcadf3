#pragma once
// Small pieces the listers share (not for use outside datasets/).
#include <filesystem>
#include <string>

#include "flowanything/datasets/sample_ref.h"

namespace fa::datasets_detail {

inline bool IsDir(const std::filesystem::path& p) {
  std::error_code ec;
  return std::filesystem::is_directory(p, ec);
}

// ROOT/SUB when there is one, else ROOT ("training" of Sintel and KITTI, "train" of Spring).
inline std::filesystem::path SubOrSelf(const std::filesystem::path& root, const char* sub) {
  return IsDir(root / sub) ? root / sub : root;
}

// A sample of files on disk.
inline SampleRef DiskSample(std::string name, std::string id, const std::filesystem::path& i1,
                            const std::filesystem::path& i2, const std::filesystem::path& flow, bool sparse = false) {
  SampleRef s;
  s.name = std::move(name);
  s.id = std::move(id);
  s.img1 = FileRef::File(i1.string());
  s.img2 = FileRef::File(i2.string());
  s.flow = FileRef::File(flow.string());
  s.sparse = sparse;
  return s;
}

}  // namespace fa::datasets_detail
