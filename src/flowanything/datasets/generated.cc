// Our generated datasets (`flowanything generate`), every layout: the manifest names each sample's
// files; for webdataset the "shard" tar is indexed once and members are referred to by byte range,
// so nothing is extracted.
#include <map>

#include "flowanything/dataset/dataset_reader.h"
#include "flowanything/dataset/layout.h"
#include "flowanything/datasets/listers.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/util/error.h"

namespace fa {

std::vector<SampleRef> ListGenerated(const std::string& root) {
  std::vector<SampleRef> out;
  std::map<std::string, std::map<std::string, TarMember>> tars;  // shard -> its index
  for (const ManifestLine& l : ReadManifest(root)) {
    const std::string where = root + "/" + ManifestFileName("") + ": line " + std::to_string(l.line_number) + " (" + l.id + ")";
    const std::map<std::string, TarMember>* index = nullptr;
    std::string tar_path;
    if (!l.record.shard.empty()) {
      tar_path = ResolveInside(root, l.record.shard, where);
      auto it = tars.find(l.record.shard);
      if (it == tars.end()) it = tars.emplace(l.record.shard, IndexTar(tar_path)).first;
      index = &it->second;
    }
    auto file = [&](const char* role, bool required) -> FileRef {
      const auto f = l.record.files.find(role);
      if (f == l.record.files.end()) {
        if (required) throw Error(where + ": names no '" + role + "' file");
        return {};
      }
      if (!index) return FileRef::File(ResolveInside(root, f->second, where));
      const auto m = index->find(f->second);
      if (m == index->end()) throw Error(where + ": " + tar_path + " has no member " + f->second);
      return FileRef::Member(tar_path, m->second);
    };
    SampleRef s;
    s.name = "fa/" + l.id;
    s.id = l.id;
    s.img1 = file("img1", true);
    s.img2 = file("img2", true);
    s.flow = file("flow", true);
    s.valid = file("valid", false);
    s.occ = file("occ", false);
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace fa
