// Middlebury's "other" set with public ground truth (other-data, other-gt-flow), for evaluation.
#include "flowanything/datasets/lister_parts.h"
#include "flowanything/datasets/listers.h"
#include "flowanything/io/dir_list.h"

namespace fs = std::filesystem;

namespace fa {

std::vector<SampleRef> ListMiddlebury(const std::string& root_in) {
  const fs::path root(root_in);
  std::vector<SampleRef> out;
  for (const fs::path& scene : SortedDirs(root / "other-gt-flow")) {
    const std::string s = scene.filename().string();
    const fs::path gt = scene / "flow10.flo";
    const fs::path i1 = root / "other-data" / s / "frame10.png", i2 = root / "other-data" / s / "frame11.png";
    if (PathExists(gt) && PathExists(i1) && PathExists(i2)) out.push_back(datasets_detail::DiskSample("middlebury/" + s, s, i1, i2, gt));
  }
  return out;
}

}  // namespace fa
