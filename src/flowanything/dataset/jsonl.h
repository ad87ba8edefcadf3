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

// One line of text for `j` (ending in '\n'). A string (or key) that is not valid UTF-8 is written
// through EscapeNonUtf8, never replaced or thrown on, so names with any bytes stay distinct.
std::string JsonLineText(const nlohmann::json& j);

// Names that are not UTF-8 (file names are bytes): valid UTF-8 comes back unchanged; otherwise
// every byte that is not part of a valid UTF-8 sequence becomes "%XX" (two upper-case hex digits)
// and every '%' becomes "%25", so the result is valid UTF-8 and UnescapeNonUtf8 restores the bytes.
std::string EscapeNonUtf8(const std::string& bytes);
// The inverse for strings EscapeNonUtf8 changed: "%XX" -> byte XX (anything else is kept).
std::string UnescapeNonUtf8(const std::string& text);
bool IsValidUtf8(const std::string& bytes);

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
