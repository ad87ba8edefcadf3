#include "flowanything/io/dir_list.h"

#include <algorithm>

namespace fa {

namespace fs = std::filesystem;

std::vector<fs::path> SortedFiles(const fs::path& dir, const std::string& suffix) {
  std::vector<fs::path> v;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file(ec) && e.path().filename().string().ends_with(suffix)) v.push_back(e.path());
  std::sort(v.begin(), v.end());
  return v;
}

std::vector<fs::path> SortedDirs(const fs::path& dir) {
  std::vector<fs::path> v;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_directory(ec)) v.push_back(e.path());
  std::sort(v.begin(), v.end());
  return v;
}

bool PathExists(const fs::path& path) {
  std::error_code ec;
  return fs::exists(path, ec);
}

}  // namespace fa
