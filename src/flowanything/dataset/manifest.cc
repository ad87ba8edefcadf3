#include "flowanything/dataset/manifest.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "flowanything/io/file.h"
#include "flowanything/util/error.h"

namespace fa {

std::vector<nlohmann::json> ReadManifestFile(const std::string& path) {
  const std::vector<unsigned char> bytes = ReadFileBytes(path);
  std::vector<nlohmann::json> lines;
  size_t start = 0;
  for (size_t i = 0; i < bytes.size(); ++i) {
    if (bytes[i] != '\n') continue;
    const std::string line(bytes.begin() + start, bytes.begin() + i);
    start = i + 1;
    if (line.empty()) continue;
    try {
      lines.push_back(nlohmann::json::parse(line));
    } catch (const nlohmann::json::exception&) {
      throw FileError(path, "malformed manifest line " + std::to_string(lines.size() + 1));
    }
  }
  return lines;  // bytes after the last newline are an unfinished line
}

Manifest::Manifest(std::string path, bool resume) : path_(std::move(path)) {
  std::string kept;
  if (resume && std::filesystem::exists(path_)) {
    for (const nlohmann::json& j : ReadManifestFile(path_)) {
      done_.insert(j.at("id").get<std::string>());
      kept += j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
    }
  }
  // Rewrite so that an unfinished last line cannot be followed by a new one.
  const std::string tmp = path_ + ".partial";
  WriteFileBytes(tmp, kept.data(), kept.size());
  std::error_code ec;
  std::filesystem::rename(tmp, path_, ec);
  if (ec) throw FileError(path_, "cannot write manifest (" + ec.message() + ")");
}

void Manifest::Append(const nlohmann::json& line) {
  const std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  std::lock_guard<std::mutex> lock(mutex_);
  FILE* f = std::fopen(path_.c_str(), "ab");
  if (!f) throw FileError(path_, "cannot append manifest line");
  const long before = std::ftell(f);
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fflush(f) == 0;
  if (!ok && before >= 0) ::ftruncate(fileno(f), before);  // no half line for the next append to join
  std::fclose(f);
  if (!ok) throw FileError(path_, "cannot append manifest line (disk full?)");
  done_.insert(line.at("id").get<std::string>());
}

}  // namespace fa
