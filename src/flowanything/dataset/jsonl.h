#pragma once
// The one JSON-lines reader and writer for every .jsonl file of a dataset (manifests, shard
// manifests, failures). Lines are written whole or not at all; readers are strict (errors name
// the file and line) or lenient (resume: a last line cut short by a crash is dropped).
#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace fa {

struct JsonLine {
  int number = 0;  // 1-based line number in the file, for errors
  nlohmann::json value;
};

enum class JsonLinesMode {
  kStrict,   // every non-blank line must be JSON, a final line without newline included
  kLenient,  // as strict, but a final line without newline (cut short by a kill) is dropped
};

// The lines of `path`; throws fa::Error "PATH: line N is not valid JSON" or naming an unreadable file.
std::vector<JsonLine> ReadJsonLines(const std::string& path, JsonLinesMode mode);

// One line of text for `j` (ending in '\n'); invalid UTF-8 in strings is replaced, never thrown on.
std::string JsonLineText(const nlohmann::json& j);

// An append-only JSON-lines file. Opening rewrites it atomically with exactly `keep` (so an
// unfinished last line can never be followed by a new one); with `lazy`, a file that would be
// empty is not created until the first Append. Append is safe from several threads.
class JsonLinesFile {
 public:
  JsonLinesFile(std::string path, const std::vector<nlohmann::json>& keep, bool lazy = false);
  ~JsonLinesFile();
  JsonLinesFile(const JsonLinesFile&) = delete;
  JsonLinesFile& operator=(const JsonLinesFile&) = delete;
  // Appends and flushes one line; on a write error the file is cut back to the line before and
  // fa::Error naming it is thrown.
  void Append(const nlohmann::json& line);
  const std::string& path() const { return path_; }
  long lines() const;

 private:
  std::string path_;
  long lines_ = 0;
  mutable std::mutex mutex_;
};

}  // namespace fa
