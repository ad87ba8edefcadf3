#pragma once
// manifest.jsonl: one JSON object per finished sample, appended only after the sample's files are
// complete on disk, so the manifest is the record of what is done.
#include <mutex>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

namespace fa {

class Manifest {
 public:
  // Opens `path`. resume = false: starts it empty. resume = true: keeps its complete lines (a last
  // line cut short by a crash is dropped from the file) and remembers their ids.
  Manifest(std::string path, bool resume);
  // Appends one line and flushes it; safe from several threads.
  void Append(const nlohmann::json& line);
  bool Done(const std::string& id) const { return done_.count(id) > 0; }
  size_t size() const { return done_.size(); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::set<std::string> done_;
  std::mutex mutex_;
};

// The complete lines of a manifest file (a line cut short is skipped); throws fa::Error naming
// the file if it cannot be read.
std::vector<nlohmann::json> ReadManifestFile(const std::string& path);

}  // namespace fa
