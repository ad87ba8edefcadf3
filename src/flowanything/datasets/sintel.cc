// MPI-Sintel training, as RAFT's MpiSintel loader and validate_sintel read it.
#include "flowanything/datasets/lister_parts.h"
#include "flowanything/datasets/listers.h"
#include "flowanything/io/dir_list.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {

std::vector<SampleRef> ListSintel(const std::string& root_in, bool clean, bool final_pass) {
  const fs::path root = datasets_detail::SubOrSelf(fs::path(root_in), "training");
  std::vector<std::string> passes;
  if (clean) passes.push_back("clean");
  if (final_pass) passes.push_back("final");
  std::vector<SampleRef> out;
  for (const std::string& pass : passes)
    for (const fs::path& scene : SortedDirs(root / pass)) {
      const std::vector<fs::path> frames = SortedFiles(scene, ".png");
      const std::string s = scene.filename().string();
      for (size_t i = 0; i + 1 < frames.size(); ++i) {
        const std::string f = frames[i].stem().string();
        const fs::path gt = root / "flow" / s / (f + ".flo");
        if (!PathExists(gt)) throw FileError(gt.string(), "missing (the flow of " + frames[i].string() + ")");
        SampleRef r = datasets_detail::DiskSample("sintel/" + pass + "/" + s + "/" + f, s + "/" + f, frames[i], frames[i + 1], gt);
        const fs::path occ = root / "occlusions" / s / (f + ".png");
        if (PathExists(occ)) r.occ = FileRef::File(occ.string());
        out.push_back(std::move(r));
      }
    }
  return out;
}

}  // namespace fa
