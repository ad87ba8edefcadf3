#include "flowanything/util/path.h"

#include <algorithm>
#include <filesystem>

namespace fa {

std::string LowerExtension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  // ASCII only, as std::tolower does in the "C" locale the program runs in: bytes of UTF-8 names stay.
  for (char& c : e)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return e;
}

bool HasExtension(const std::string& path, std::initializer_list<std::string_view> exts) {
  const std::string e = LowerExtension(path);
  return std::find(exts.begin(), exts.end(), e) != exts.end();
}

bool IsImagePath(const std::string& path) {
  return HasExtension(path, {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm"});
}

}  // namespace fa
