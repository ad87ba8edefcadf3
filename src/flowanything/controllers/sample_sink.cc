#include "flowanything/controllers/sample_sink.h"

#include <filesystem>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {

void DirectorySink::Put(long ordinal, EncodedSample sample) {
  writer_.WriteFiles(sample);
  Accounted(ordinal, std::move(sample.line));
}

void DirectorySink::Fail(long ordinal) { Accounted(ordinal, std::nullopt); }

void DirectorySink::Accounted(long ordinal, std::optional<nlohmann::json> line) {
  std::lock_guard<std::mutex> lock(mutex_);
  ready_[ordinal] = std::move(line);
  while (next_ < expected_.size()) {
    if (early_.erase(expected_[next_])) {  // appended out of order already
      ++next_;
      continue;
    }
    const auto it = ready_.find(expected_[next_]);
    if (it == ready_.end()) break;
    if (it->second) manifest_->Append(*it->second);
    ready_.erase(it);
    ++next_;
  }
  // A sample held back is redone after a kill: when one slow pair holds back many (a huge photo
  // loading), give up the order rather than let the loss grow.
  if (ready_.size() > kMaxHeld) {
    for (const auto& [o, l] : ready_) {
      if (l) manifest_->Append(*l);
      early_.insert(o);
    }
    ready_.clear();
  }
}

void DirectorySink::Flush() {
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& [ordinal, line] : ready_)
    if (line) manifest_->Append(*line);
  ready_.clear();
  early_.clear();
}

struct TarShardSink::State {
  std::unique_ptr<TarWriter> writer;
  std::vector<nlohmann::json> lines;
  std::set<long> accounted;
  bool broken = false;
};

TarShardSink::TarShardSink(std::string dir, const RunPlan& plan, Manifest* manifest)
    : dir_(std::move(dir)), plan_(plan), manifest_(manifest) {}

TarShardSink::~TarShardSink() = default;

void TarShardSink::RecoverLines(long tar) {
  const std::string path = dir_ + "/" + plan_.TarName(tar);
  for (const TarMember& m : ListTar(path)) {  // in archive order; only the small .json members are read
    if (!m.name.ends_with(".json")) continue;
    const std::vector<unsigned char> data = ReadFileRange(path, m.offset, m.size, 1 << 24, path + ":" + m.name);
    const nlohmann::json line = nlohmann::json::parse(std::string(data.begin(), data.end()));
    if (!manifest_->Done(line.at("id").get<std::string>())) manifest_->Append(line);
  }
}

void TarShardSink::Put(long ordinal, EncodedSample sample) {
  const long t = ordinal / plan_.tar_shard_size;
  sample.line["shard"] = plan_.TarName(t);
  const std::string json = JsonLineText(sample.line);
  // Check every member name before writing any, so a sample goes in whole or not at all.
  for (const EncodedFile& f : sample.files)
    if (f.rel_path.size() > 100) throw Error("tar member name over 100 bytes: " + f.rel_path);
  const std::string json_name = DatasetLayout::WebDatasetKey(sample.id) + ".json";
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = open_[t];
  if (!slot) slot = std::make_unique<State>();
  State& s = *slot;
  if (!s.accounted.insert(ordinal).second) return;
  try {
    if (!s.writer) s.writer = std::make_unique<TarWriter>(dir_ + "/" + plan_.TarName(t) + ".partial");
    for (const EncodedFile& f : sample.files) s.writer->Add(f.rel_path, f.bytes);
    s.writer->Add(json_name, std::vector<unsigned char>(json.begin(), json.end() - 1));  // no newline
  } catch (...) {
    s.broken = true;  // the tar may hold half a member: never rename it
    Finalize(t, s);
    throw;
  }
  s.lines.push_back(std::move(sample.line));
  Finalize(t, s);
}

void TarShardSink::Fail(long ordinal) {
  const long t = ordinal / plan_.tar_shard_size;
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = open_[t];
  if (!slot) slot = std::make_unique<State>();
  if (slot->accounted.insert(ordinal).second) Finalize(t, *slot);
}

void TarShardSink::Finalize(long t, State& s) {
  const long expected = std::min<long>(plan_.tar_shard_size, plan_.total - t * plan_.tar_shard_size);
  if (static_cast<long>(s.accounted.size()) < expected) return;
  std::unique_ptr<State> done = std::move(open_[t]);
  open_.erase(t);
  if (!done->writer || done->broken) return;
  done->writer->Finish();
  fs::rename(dir_ + "/" + plan_.TarName(t) + ".partial", dir_ + "/" + plan_.TarName(t));
  for (const nlohmann::json& line : done->lines) manifest_->Append(line);
}

}  // namespace fa
