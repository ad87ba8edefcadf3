#include "flowanything/dataset/manifest.h"

#include <filesystem>

#include "flowanything/util/error.h"

namespace fa {

std::vector<ManifestRecord> ReadManifestRecords(const std::string& path, JsonLinesMode mode) {
  std::vector<ManifestRecord> records;
  for (const JsonLine& l : ReadJsonLines(path, mode))
    records.push_back(ManifestRecord::FromJson(l.value, path + ": line " + std::to_string(l.number)));
  return records;
}

std::vector<nlohmann::json> ReadManifestFile(const std::string& path) {
  std::vector<nlohmann::json> lines;
  for (JsonLine& l : ReadJsonLines(path, JsonLinesMode::kLenient)) lines.push_back(std::move(l.value));
  return lines;
}

Manifest::Manifest(std::string path, bool resume) {
  std::vector<nlohmann::json> keep;
  if (resume && std::filesystem::exists(path)) {
    for (const JsonLine& l : ReadJsonLines(path, JsonLinesMode::kLenient)) {
      const ManifestRecord r = ManifestRecord::FromJson(l.value, path + ": line " + std::to_string(l.number));
      done_.insert(r.id);
      keep.push_back(l.value);
    }
  }
  file_ = std::make_unique<JsonLinesFile>(std::move(path), keep);
}

bool Manifest::Done(const std::string& id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return done_.count(id) > 0;
}

size_t Manifest::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return done_.size();
}

void Manifest::Append(const nlohmann::json& line) {
  const std::string id = line.at("id").get<std::string>();
  std::lock_guard<std::mutex> lock(mutex_);
  file_->Append(line);
  done_.insert(id);
}

}  // namespace fa
