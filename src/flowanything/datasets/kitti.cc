// KITTI 2015 training, as RAFT's KITTI loader and validate_kitti read it.
#include "flowanything/datasets/lister_parts.h"
#include "flowanything/datasets/listers.h"
#include "flowanything/io/dir_list.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {

std::vector<SampleRef> ListKitti(const std::string& root_in) {
  const fs::path root = datasets_detail::SubOrSelf(fs::path(root_in), "training");
  std::vector<SampleRef> out;
  for (const fs::path& gt : SortedFiles(root / "flow_occ", "_10.png")) {
    const std::string stem = gt.stem().string();  // NNNNNN_10
    const std::string id = stem.substr(0, stem.size() - 3);
    const fs::path i1 = root / "image_2" / (id + "_10.png"), i2 = root / "image_2" / (id + "_11.png");
    if (!PathExists(i1) || !PathExists(i2)) throw FileError(i1.string(), "missing (the image_2 pair of " + gt.string() + ")");
    SampleRef r = datasets_detail::DiskSample("kitti/" + stem, stem, i1, i2, gt, true);
    const fs::path noc = root / "flow_noc" / (id + "_10.png");
    if (PathExists(noc)) r.noc = FileRef::File(noc.string());
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace fa
