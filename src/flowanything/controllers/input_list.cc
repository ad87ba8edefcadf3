#include "flowanything/controllers/input_list.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include "flowanything/io/file.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

std::string LowerExt(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), ::tolower);
  return e;
}

std::vector<std::string> SortedFiles(const std::string& dir, bool (*keep)(const std::string&)) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw FileError(dir, "no such folder");
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file() && keep(e.path().string())) out.push_back(e.path().string());
  if (ec) throw FileError(dir, "cannot list folder (" + ec.message() + ")");
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

bool IsImageFile(const std::string& path) {
  static const char* exts[] = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm"};
  const std::string e = LowerExt(path);
  return std::any_of(std::begin(exts), std::end(exts), [&](const char* x) { return e == x; });
}

bool IsDepthFile(const std::string& path) {
  static const char* exts[] = {".png", ".pfm", ".tif", ".tiff", ".exr"};
  const std::string e = LowerExt(path);
  return std::any_of(std::begin(exts), std::end(exts), [&](const char* x) { return e == x; });
}

namespace {

std::vector<InputItem> MatchInputs(std::vector<InputItem> items, const std::string& depths_dir,
                                   const std::string& masks_dir);

}  // namespace

std::vector<InputItem> ListInputs(const std::string& images_dir, const std::string& depths_dir,
                                  const std::string& masks_dir) {
  std::vector<InputItem> items;
  for (const std::string& p : SortedFiles(images_dir, IsImageFile))
    items.push_back({p, "", "", fs::path(p).stem().string()});
  if (items.empty()) throw FileError(images_dir, "no images (png, jpg, jpeg, bmp, tif, tiff, webp, ppm)");
  return MatchInputs(std::move(items), depths_dir, masks_dir);
}

std::vector<InputItem> ListInputsFromFile(const std::string& list_path, const std::string& depths_dir,
                                          const std::string& masks_dir) {
  const std::vector<unsigned char> bytes = ReadFileBytes(list_path);
  std::vector<InputItem> items;
  std::string line;
  auto flush = [&] {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) line.pop_back();
    if (!line.empty() && line[0] != '#') items.push_back({line, "", "", fs::path(line).stem().string()});
    line.clear();
  };
  for (unsigned char c : bytes) {
    if (c == '\n') flush();
    else line.push_back(static_cast<char>(c));
  }
  flush();
  if (items.empty()) throw FileError(list_path, "lists no images");
  return MatchInputs(std::move(items), depths_dir, masks_dir);
}

namespace {

std::vector<InputItem> MatchInputs(std::vector<InputItem> items, const std::string& depths_dir,
                                   const std::string& masks_dir) {
  {
    std::map<std::string, std::string> seen;
    for (const InputItem& it : items) {
      const auto [pos, fresh] = seen.emplace(it.stem, it.image);
      if (!fresh) throw FileError(it.image, "has the same stem as " + pos->second + " (sample ids would collide)");
    }
  }
  if (!masks_dir.empty()) {
    std::map<std::string, std::string> masks;
    for (const std::string& p : SortedFiles(masks_dir, IsImageFile)) masks.emplace(fs::path(p).stem().string(), p);
    for (InputItem& it : items) {
      const auto f = masks.find(it.stem);
      if (f != masks.end()) it.mask = f->second;
    }
  }
  if (depths_dir.empty()) return items;
  std::map<std::string, std::vector<std::string>> by_stem;
  for (const std::string& p : SortedFiles(depths_dir, IsDepthFile)) by_stem[fs::path(p).stem().string()].push_back(p);
  for (InputItem& it : items) {
    const auto f = by_stem.find(it.stem);
    if (f == by_stem.end()) {
      it.depth_missing = true;
      continue;
    }
    if (f->second.size() > 1) throw FileError(it.image, "several depth files with stem '" + it.stem + "' in " + depths_dir);
    it.depth = f->second.front();
  }
  return items;
}

}  // namespace

}  // namespace fa
