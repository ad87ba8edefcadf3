#include "flowanything/dataset/jsonl.h"

#include <unistd.h>

#include <filesystem>

#include "flowanything/io/file.h"
#include "flowanything/util/error.h"

namespace fa {

std::vector<JsonLine> ReadJsonLines(const std::string& path, JsonLinesMode mode) {
  const std::vector<unsigned char> bytes = ReadFileBytes(path);
  std::vector<JsonLine> lines;
  size_t start = 0;
  int number = 0;
  while (start < bytes.size()) {
    size_t end = start;
    while (end < bytes.size() && bytes[end] != '\n') ++end;
    const bool terminated = end < bytes.size();
    ++number;
    const std::string text(bytes.begin() + start, bytes.begin() + end);
    start = end + 1;
    if (!terminated && mode == JsonLinesMode::kLenient) break;  // cut short by a crash
    if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      lines.push_back({number, nlohmann::json::parse(text)});
    } catch (const nlohmann::json::exception&) {
      throw FileError(path, "line " + std::to_string(number) + " is not valid JSON");
    }
  }
  return lines;
}

std::string JsonLineText(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

JsonLinesFile::JsonLinesFile(std::string path, const std::vector<nlohmann::json>& keep, bool lazy) : path_(std::move(path)) {
  std::error_code ec;
  if (lazy && keep.empty()) {
    std::filesystem::remove(path_, ec);
    return;
  }
  std::string text;
  for (const nlohmann::json& j : keep) text += JsonLineText(j);
  const std::string tmp = path_ + ".partial";
  WriteFileBytes(tmp, text.data(), text.size());
  std::filesystem::rename(tmp, path_, ec);
  if (ec) throw FileError(path_, "cannot write (" + ec.message() + ")");
  lines_ = static_cast<long>(keep.size());
}

JsonLinesFile::~JsonLinesFile() = default;

long JsonLinesFile::lines() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return lines_;
}

void JsonLinesFile::Append(const nlohmann::json& line) {
  const std::string text = JsonLineText(line);
  std::lock_guard<std::mutex> lock(mutex_);
  FILE* f = std::fopen(path_.c_str(), "ab");
  if (!f) throw FileError(path_, "cannot append a line");
  const long before = std::ftell(f);
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fflush(f) == 0;
  if (!ok && before >= 0 && ::ftruncate(fileno(f), before) != 0) {
    // nothing more to do: the error below names the file
  }
  std::fclose(f);
  if (!ok) throw FileError(path_, "cannot append a line (disk full?)");
  ++lines_;
}

}  // namespace fa
