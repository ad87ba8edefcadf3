#pragma once
// manifest.jsonl: one JSON object per finished sample, appended only after the sample's files are
// complete on disk, so the manifest is the record of what is done.
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/manifest_record.h"

namespace fa {

class Manifest {
 public:
  // Opens `path`. resume = false: starts it empty. resume = true: keeps its complete lines (a last
  // line cut short by a crash is dropped from the file) and remembers their ids.
  Manifest(std::string path, bool resume);
  // Appends one line and flushes it; safe from several threads.
  void Append(const nlohmann::json& line);
  bool Done(const std::string& id) const;
  size_t size() const;
  const std::string& path() const { return file_->path(); }

 private:
  std::unique_ptr<JsonLinesFile> file_;
  std::set<std::string> done_;
  mutable std::mutex mutex_;
};

// The records of a manifest file. Lenient (resume): a last line cut short is dropped. Strict
// (readers): errors name the file and line. Either way a line that is not a manifest record (no
// string id, no files object, a field of the wrong type) is a fa::Error naming file and line.
std::vector<ManifestRecord> ReadManifestRecords(const std::string& path, JsonLinesMode mode);
// The lines of a manifest file as JSON, read leniently (a last line cut short is dropped).
std::vector<nlohmann::json> ReadManifestFile(const std::string& path);

}  // namespace fa
