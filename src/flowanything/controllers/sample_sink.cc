#include "flowanything/controllers/sample_sink.h"

#include <algorithm>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/layout.h"
#include "flowanything/io/file.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/util/error.h"

namespace fa {

void DirectorySink::Put(long ordinal, EncodedSample sample) {
  writer_.WriteFiles(sample);
  Accounted(ordinal, std::move(sample.line));
}

void DirectorySink::Fail(long ordinal) { Accounted(ordinal, std::nullopt); }

void DirectorySink::Accounted(long ordinal, std::optional<nlohmann::json> line) {
  std::lock_guard<std::mutex> lock(mutex_);
  lines_.Add(ordinal, std::move(line), [&](long, const nlohmann::json& l) { manifest_->Append(l); });
}

void DirectorySink::Flush() {
  std::lock_guard<std::mutex> lock(mutex_);
  lines_.ReleaseAll([&](long, const nlohmann::json& l) { manifest_->Append(l); });
}

struct TarShardSink::State {
  explicit State(std::vector<long> order) : samples(std::move(order), kMaxHeld) {}
  std::unique_ptr<TarWriter> writer;
  std::vector<std::pair<long, nlohmann::json>> lines;  // (ordinal, line) of the samples written
  std::set<long> accounted;
  InOrder<EncodedSample> samples;  // accounted for, waiting for earlier ones
  bool broken = false;
};

TarShardSink::TarShardSink(std::string dir, const RunPlan& plan, Manifest* manifest, const std::vector<long>& expected)
    : dir_(std::move(dir)), plan_(plan), manifest_(manifest) {
  for (long o : expected) {
    const long t = o / plan_.tar_shard_size;
    if (order_.find(t) == order_.end()) tars_.push_back(t);
    order_[t].push_back(o);
  }
}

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
  sample.line["shard"] = plan_.TarName(ordinal / plan_.tar_shard_size);
  // Check every member name before writing any, so a sample goes in whole or not at all.
  for (const EncodedFile& f : sample.files)
    if (f.rel_path.size() > 100) throw Error("tar member name over 100 bytes: " + f.rel_path);
  Accounted(ordinal, std::move(sample));
}

void TarShardSink::Fail(long ordinal) { Accounted(ordinal, std::nullopt); }

void TarShardSink::Accounted(long ordinal, std::optional<EncodedSample> sample) {
  const long t = ordinal / plan_.tar_shard_size;
  std::lock_guard<std::mutex> lock(mutex_);
  auto& slot = open_[t];
  if (!slot) slot = std::make_unique<State>(order_[t]);
  State& s = *slot;
  if (!s.accounted.insert(ordinal).second) return;
  if (!s.broken) {  // after a failed write the run is stopping, and this tar stays debris
    const auto write = [&](long o, EncodedSample& e) { Write(t, s, o, e); };
    try {
      s.samples.Add(ordinal, std::move(sample), write);
      if (static_cast<long>(s.accounted.size()) >= TarSize(t)) s.samples.ReleaseAll(write);  // nothing more can come
    } catch (...) {
      s.broken = true;  // the tar may hold half a member: never rename it
      s.samples.Drop();
      Finalize(t, s);
      throw;
    }
  }
  Finalize(t, s);
}

void TarShardSink::Write(long t, State& s, long ordinal, EncodedSample& sample) {
  const std::string json = JsonLineText(sample.line);
  const std::string json_name = DatasetLayout::WebDatasetKey(sample.id) + ".json";
  if (!s.writer) s.writer = std::make_unique<TarWriter>(PartialPath(dir_ + "/" + plan_.TarName(t)));
  for (const EncodedFile& f : sample.files) s.writer->Add(f.rel_path, f.bytes);
  s.writer->Add(json_name, std::vector<unsigned char>(json.begin(), json.end() - 1));  // no newline
  s.lines.emplace_back(ordinal, std::move(sample.line));
}

void TarShardSink::Finalize(long t, State& s) {
  if (static_cast<long>(s.accounted.size()) < TarSize(t)) return;
  std::unique_ptr<State> done = std::move(open_[t]);
  open_.erase(t);
  std::vector<nlohmann::json>& lines = finished_[t];  // empty for a tar not renamed
  if (done->writer && !done->broken) {
    done->writer->Finish();
    CommitPartial(dir_ + "/" + plan_.TarName(t));  // not an AtomicFile: a broken tar stays as debris
    std::sort(done->lines.begin(), done->lines.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (auto& [o, line] : done->lines) lines.push_back(std::move(line));
  }
  AppendFinishedLines();
}

void TarShardSink::AppendFinishedLines() {
  while (next_tar_ < tars_.size()) {
    const auto it = finished_.find(tars_[next_tar_]);
    if (it == finished_.end()) break;
    for (const nlohmann::json& line : it->second) manifest_->Append(line);
    finished_.erase(it);
    ++next_tar_;
  }
}

void TarShardSink::Flush() {
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& [t, lines] : finished_)  // in tar order, also those behind an unfinished tar
    for (const nlohmann::json& line : lines) manifest_->Append(line);
  finished_.clear();
}

}  // namespace fa
