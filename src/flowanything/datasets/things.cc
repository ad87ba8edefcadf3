// FlyingThings3D, as RAFT's FlyingThings3D loader reads it (left camera, TRAIN).
#include <algorithm>

#include "flowanything/datasets/lister_parts.h"
#include "flowanything/datasets/listers.h"
#include "flowanything/io/dir_list.h"

namespace fs = std::filesystem;

namespace fa {

std::vector<SampleRef> ListThings(const std::string& root_in, bool clean, bool final_pass) {
  const fs::path root(root_in);
  std::vector<SampleRef> out;
  std::vector<std::string> passes;
  if (clean) passes.push_back("frames_cleanpass");
  if (final_pass) passes.push_back("frames_finalpass");
  for (const std::string& pass : passes)
    for (const std::string direction : {"into_future", "into_past"})
      for (const fs::path& letter : SortedDirs(root / pass / "TRAIN"))
        for (const fs::path& seq : SortedDirs(letter)) {
          const fs::path rel = fs::path(letter.filename()) / seq.filename();
          const std::vector<fs::path> images = SortedFiles(seq / "left", ".png");
          const std::vector<fs::path> flows = SortedFiles(root / "optical_flow" / "TRAIN" / rel / direction / "left", ".pfm");
          const size_t n = std::min(images.size(), flows.size());
          for (size_t i = 0; i + 1 < n; ++i) {
            const bool future = direction == "into_future";
            const size_t a = future ? i : i + 1, b = future ? i + 1 : i;
            const std::string id = pass + "/" + rel.string() + "/" + direction + "/" + images[a].stem().string();
            out.push_back(datasets_detail::DiskSample("things/" + id, id, images[a], images[b], flows[a]));
          }
        }
  return out;
}

}  // namespace fa
