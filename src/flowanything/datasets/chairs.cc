// FlyingChairs, as RAFT's FlyingChairs loader reads it.
#include <fstream>
#include <sstream>

#include "flowanything/datasets/lister_parts.h"
#include "flowanything/datasets/listers.h"
#include "flowanything/io/dir_list.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

std::vector<int> ReadSplit(const fs::path& path) {
  std::ifstream f(path);
  if (!f) throw FileError(path.string(), "cannot read");
  std::vector<int> v;
  std::string line;
  int n = 0;
  while (std::getline(f, line)) {
    ++n;
    std::istringstream in(line);
    int x;
    if (in >> x) v.push_back(x);
    else if (line.find_first_not_of(" \t\r") != std::string::npos)
      throw FileError(path.string(), "line " + std::to_string(n) + " is not an integer");
  }
  return v;
}

}  // namespace

std::vector<SampleRef> ListChairs(const std::string& root_in, std::vector<std::string>* notes) {
  fs::path root(root_in);
  if (root.has_parent_path() && root.filename().empty()) root = root.parent_path();  // "x/data/" -> "x/data"
  const fs::path data = datasets_detail::SubOrSelf(root, "data");
  // The split under RAFT's name (its repository's chairs_split.txt) or under the download's
  // (FlyingChairs_release/FlyingChairs_train_val.txt): the same 22,872 lines of 1 (train) / 2 (val).
  fs::path split_path;
  for (const fs::path& dir : {root, data, data.parent_path()})
    for (const char* name : {"chairs_split.txt", "FlyingChairs_train_val.txt"})
      if (split_path.empty() && PathExists(dir / name)) split_path = dir / name;
  const std::vector<int> split = split_path.empty() ? std::vector<int>{} : ReadSplit(split_path);
  const std::vector<fs::path> flows = SortedFiles(data, "_flow.flo");
  if (!split_path.empty() && split.size() != flows.size())
    throw FileError(data.string(), "holds " + std::to_string(flows.size()) + " flows but " + split_path.string() +
                                       " has " + std::to_string(split.size()) + " lines");
  if (split_path.empty() && !flows.empty() && notes)
    notes->push_back("chairs:" + root_in + ": no split file (FlyingChairs_train_val.txt or chairs_split.txt in " +
                     data.parent_path().string() + " or " + data.string() + "), so all " + std::to_string(flows.size()) +
                     " pairs are used, the validation pairs included");
  std::vector<SampleRef> out;
  for (size_t i = 0; i < flows.size(); ++i) {
    if (!split.empty() && split[i] != 1) continue;  // 1 = training, 2 = validation
    const std::string name = flows[i].filename().string();
    const std::string id = name.substr(0, name.size() - std::string("_flow.flo").size());
    out.push_back(datasets_detail::DiskSample("chairs/" + id, id, data / (id + "_img1.ppm"), data / (id + "_img2.ppm"), flows[i]));
  }
  return out;
}

}  // namespace fa
