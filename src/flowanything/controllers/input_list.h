#pragma once
// Which images a run processes, and the depth file of each (matched by file stem).
#include <string>
#include <vector>

namespace fa {

struct InputItem {
  std::string image;
  std::string depth;  // empty: no depth file (the caller decides what that means)
  std::string mask;   // instance mask; empty: none
  std::string stem;
  bool depth_missing = false;  // a depth folder was given but holds no file of this stem
};

// Throws fa::Error naming both files when two inputs have the same stem (their sample ids would
// collide) or, with `webdataset_keys`, the same webdataset key (DatasetLayout::WebDatasetKey).
void CheckUniqueStems(const std::vector<InputItem>& items, bool webdataset_keys = false);
// Depth maps by extension (photos: IsImagePath of util/path.h).
bool IsDepthFile(const std::string& path);

// Images of `images_dir` (not recursive, sorted by name) with the depth file of the same stem in
// `depths_dir`. Throws fa::Error for a missing folder, no images, a missing or ambiguous depth.
// Without `depths_dir`, depth comes from a model or the prior. A photo without a depth file of
// its stem is kept with depth_missing set, so that a run records it as a failure and goes on.
// With `masks_dir`, each image also gets the instance mask of the same stem if there is one.
std::vector<InputItem> ListInputs(const std::string& images_dir, const std::string& depths_dir,
                                  const std::string& masks_dir = "");
// The same from a text file of photo paths, one per line (blank lines and lines starting with #
// are skipped; relative paths are relative to the current folder).
std::vector<InputItem> ListInputsFromFile(const std::string& list_path, const std::string& depths_dir,
                                          const std::string& masks_dir = "");

}  // namespace fa
