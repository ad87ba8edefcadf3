#include "flowanything/controllers/input_list.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include "flowanything/dataset/layout.h"
#include "flowanything/io/file.h"
#include "flowanything/util/error.h"
#include "flowanything/util/path.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

std::vector<std::string> SortedFiles(const std::string& dir, bool (*keep)(const std::string&)) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw FileError(dir, "no such folder");
  std::vector<std::string> out;
  // Every entry with a wanted extension that is not a folder: a bad one (a symlink loop, a
  // dangling link, an entry that cannot be stat'ed, a FIFO) is kept, so that reading it fails and
  // the run records it as a failed input like a bad photo and goes on.
  fs::directory_iterator it(dir, fs::directory_options::skip_permission_denied, ec);
  if (ec) throw FileError(dir, "cannot list folder (" + ec.message() + ")");
  for (; it != fs::directory_iterator(); it.increment(ec)) {
    if (ec) break;
    std::error_code sec;
    const bool dir_entry = it->is_directory(sec);
    if (!dir_entry && keep(it->path().string())) out.push_back(it->path().string());
  }
  if (ec) throw FileError(dir, "cannot list folder (" + ec.message() + ")");
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

void CheckUniqueStems(const std::vector<InputItem>& items, bool webdataset_keys) {
  std::map<std::string, std::string> seen;
  for (const InputItem& it : items) {
    const auto [pos, fresh] = seen.emplace(it.stem, it.image);
    if (!fresh) throw FileError(it.image, "has the same stem as " + pos->second + " (sample ids would collide)");
  }
  if (!webdataset_keys) return;
  // Webdataset keys replace dots: "a.x" and "a_x" would both be key "a_x_000".
  std::map<std::string, std::string> keys;
  for (const InputItem& it : items) {
    const std::string key = DatasetLayout::WebDatasetKey(it.stem);
    const auto [pos, fresh] = keys.emplace(key, it.image);
    if (!fresh)
      throw FileError(it.image, "and " + pos->second + " have the same webdataset key '" + key +
                                    "_NNN' (dots become '_'): rename one of them or set " + FieldRef("layout") + " to samples");
  }
}

bool IsDepthFile(const std::string& path) { return HasExtension(path, {".png", ".pfm", ".tif", ".tiff", ".exr"}); }

namespace {

std::vector<InputItem> MatchInputs(std::vector<InputItem> items, const std::string& depths_dir,
                                   const std::string& masks_dir);

}  // namespace

std::vector<InputItem> ListInputs(const std::string& images_dir, const std::string& depths_dir,
                                  const std::string& masks_dir) {
  std::vector<InputItem> items;
  for (const std::string& p : SortedFiles(images_dir, IsImagePath))
    items.push_back({p, "", "", SampleStem(p)});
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
    if (!line.empty() && line[0] != '#') items.push_back({line, "", "", SampleStem(line)});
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
  CheckUniqueStems(items);
  if (!masks_dir.empty()) {
    std::map<std::string, std::string> masks;
    for (const std::string& p : SortedFiles(masks_dir, IsImagePath)) masks.emplace(SampleStem(p), p);
    for (InputItem& it : items) {
      const auto f = masks.find(it.stem);
      if (f != masks.end()) it.mask = f->second;
    }
  }
  if (depths_dir.empty()) return items;
  std::map<std::string, std::vector<std::string>> by_stem;
  for (const std::string& p : SortedFiles(depths_dir, IsDepthFile)) by_stem[SampleStem(p)].push_back(p);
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
