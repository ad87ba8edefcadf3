// HD1K, as RAFT's HD1K loader reads it.
#include <cstdio>

#include "flowanything/datasets/lister_parts.h"
#include "flowanything/datasets/listers.h"
#include "flowanything/io/dir_list.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {

std::vector<SampleRef> ListHd1k(const std::string& root_in) {
  const fs::path root(root_in);
  std::vector<SampleRef> out;
  const std::vector<fs::path> all_flows = SortedFiles(root / "hd1k_flow_gt" / "flow_occ", ".png");
  const std::vector<fs::path> all_images = SortedFiles(root / "hd1k_input" / "image_2", ".png");
  for (int seq = 0;; ++seq) {
    char prefix[16];
    std::snprintf(prefix, sizeof prefix, "%06d_", seq);
    auto of_seq = [&](const std::vector<fs::path>& v) {
      std::vector<fs::path> r;
      for (const fs::path& p : v)
        if (p.filename().string().rfind(prefix, 0) == 0) r.push_back(p);
      return r;
    };
    const std::vector<fs::path> flows = of_seq(all_flows), images = of_seq(all_images);
    if (flows.empty()) break;
    for (size_t i = 0; i + 1 < flows.size(); ++i) {
      if (i + 1 >= images.size()) throw FileError(flows[i].string(), "has no image pair in hd1k_input/image_2");
      const std::string id = flows[i].stem().string();
      out.push_back(datasets_detail::DiskSample("hd1k/" + id, id, images[i], images[i + 1], flows[i], true));
    }
  }
  return out;
}

}  // namespace fa
