// Spring train, as SEA-RAFT's Spring loader reads it.
#include <cstdio>

#include "flowanything/datasets/lister_parts.h"
#include "flowanything/datasets/listers.h"
#include "flowanything/io/dir_list.h"

namespace fs = std::filesystem;

namespace fa {

std::vector<SampleRef> ListSpring(const std::string& root_in) {
  const fs::path root = datasets_detail::SubOrSelf(fs::path(root_in), "train");
  std::vector<SampleRef> out;
  auto flow_path = [&](const fs::path& scene, const char* dir, const std::string& cam, size_t frame) {
    char name[64];
    std::snprintf(name, sizeof name, "flow_%s_%s_%04zu.flo5", dir, cam.c_str(), frame);
    return scene / ("flow_" + std::string(dir) + "_" + cam) / name;
  };
  for (const fs::path& scene : SortedDirs(root))
    for (const std::string cam : {"left", "right"}) {
      const std::vector<fs::path> images = SortedFiles(scene / ("frame_" + cam), ".png");
      const std::string s = scene.filename().string();
      auto add = [&](const char* dir, size_t a, size_t b, size_t frame) {
        const std::string id = s + "/" + cam + "/" + dir + "/" + images[a].stem().string();
        SampleRef r = datasets_detail::DiskSample("spring/" + id, id, images[a], images[b], flow_path(scene, dir, cam, frame));
        r.subsample = 2;
        out.push_back(std::move(r));
      };
      for (size_t frame = 1; frame < images.size(); ++frame) add("FW", frame - 1, frame, frame);
      for (size_t frame = images.size(); frame >= 2; --frame) add("BW", frame - 1, frame - 2, frame);
    }
  return out;
}

}  // namespace fa
