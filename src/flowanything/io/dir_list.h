#pragma once
// Folder listings in a stable order (Python's sorted(glob(...))), for the readers of datasets laid
// out as downloaded. An unreadable or missing folder lists as empty; callers say what they expected.
#include <filesystem>
#include <string>
#include <vector>

namespace fa {

// Regular files of `dir` whose names end with `suffix` (e.g. ".png", "_10.png"), sorted.
std::vector<std::filesystem::path> SortedFiles(const std::filesystem::path& dir, const std::string& suffix);
// Sub-folders of `dir`, sorted.
std::vector<std::filesystem::path> SortedDirs(const std::filesystem::path& dir);
// True when `path` exists; an unreadable path counts as missing (no exception).
bool PathExists(const std::filesystem::path& path);

}  // namespace fa
