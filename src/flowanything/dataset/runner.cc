#include "flowanything/dataset/runner.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cctype>
#include <csignal>
#include <exception>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "flowanything/dataset/manifest.h"
#include "flowanything/io/file.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"
#include "flowanything/util/rng.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void OnStopSignal(int) { g_stop = true; }

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

std::string SampleId(const std::string& stem, int pair) {
  char id[16];
  std::snprintf(id, sizeof id, "_%03d", pair);
  return stem + id;
}

// JSON text that never throws on invalid UTF-8 (file names are bytes, not always UTF-8).
std::string Dump(const nlohmann::json& j) { return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace); }

// Tar shards of the webdataset layout. Sample ordinal o (input index * pairs + pair) belongs to
// tar o / size; a tar is written as NAME.partial while samples arrive, renamed when every ordinal
// in it is accounted for (written or failed), and only then are its manifest lines appended (a
// resume restores lines a kill cut off from a renamed tar, see RecoverLines). A tar with a write
// error is never renamed: it stays debris that --resume removes and redoes.
class TarShards {
 public:
  TarShards(std::string dir, std::string prefix, int size, long total, Manifest* manifest)
      : dir_(std::move(dir)), prefix_(std::move(prefix)), size_(size), total_(total), manifest_(manifest) {}

  std::string Name(long tar) const {
    char n[32];
    std::snprintf(n, sizeof n, "%06ld.tar", tar);
    return prefix_ + n;
  }
  bool IsOurs(const std::string& file) const {  // PREFIX + 6 digits + .tar[.partial]
    if (!file.starts_with(prefix_) || file.size() < prefix_.size() + 10) return false;
    for (size_t i = prefix_.size(); i < prefix_.size() + 6; ++i)
      if (!std::isdigit(static_cast<unsigned char>(file[i]))) return false;
    const std::string rest = file.substr(prefix_.size() + 6);
    return rest == ".tar" || rest == ".tar.partial";
  }
  bool Complete(long tar) const { return fs::exists(dir_ + "/" + Name(tar)); }
  long Tars() const { return (total_ + size_ - 1) / size_; }

  // A kill between renaming a tar and appending its lines leaves lines missing: take them from
  // the tar's own json members.
  void RecoverLines(long tar) {
    for (const auto& [name, data] : ReadTar(dir_ + "/" + Name(tar))) {
      if (!name.ends_with(".json")) continue;
      const nlohmann::json line = nlohmann::json::parse(std::string(data.begin(), data.end()));
      if (!manifest_->Done(line.at("id").get<std::string>())) manifest_->Append(line);
    }
  }

  void Add(long ordinal, EncodedSample sample) {
    const long t = ordinal / size_;
    sample.line["shard"] = Name(t);
    const std::string json = Dump(sample.line);
    // Check every member name before writing any, so a sample goes in whole or not at all.
    for (const EncodedFile& f : sample.files)
      if (f.rel_path.size() > 100) throw Error("tar member name over 100 bytes: " + f.rel_path);
    const std::string json_name = sample.files.empty() ? sample.id + ".json"
                                                       : sample.files[0].rel_path.substr(0, sample.files[0].rel_path.find('.')) + ".json";
    std::lock_guard<std::mutex> lock(mutex_);
    State& s = open_[t];
    if (!s.accounted_ordinals.insert(ordinal).second) return;
    try {
      if (!s.writer) s.writer = std::make_unique<TarWriter>(dir_ + "/" + Name(t) + ".partial");
      for (const EncodedFile& f : sample.files) s.writer->Add(f.rel_path, f.bytes);
      s.writer->Add(json_name, std::vector<unsigned char>(json.begin(), json.end()));
    } catch (...) {
      s.broken = true;  // the tar may hold half a member: never rename it
      Finalize(t, s);
      throw;
    }
    s.lines.push_back(std::move(sample.line));
    Finalize(t, s);
  }
  void Fail(long ordinal) {
    const long t = ordinal / size_;
    std::lock_guard<std::mutex> lock(mutex_);
    State& s = open_[t];
    if (s.accounted_ordinals.insert(ordinal).second) Finalize(t, s);
  }

 private:
  struct State {
    std::unique_ptr<TarWriter> writer;
    std::vector<nlohmann::json> lines;
    std::set<long> accounted_ordinals;
    bool broken = false;
  };
  // Once every ordinal of tar t is accounted for: finish, rename, append its lines.
  void Finalize(long t, State& s) {
    const long expected = std::min<long>(size_, total_ - t * size_);
    if (static_cast<long>(s.accounted_ordinals.size()) < expected) return;
    State done = std::move(s);
    open_.erase(t);
    if (!done.writer || done.broken) return;
    done.writer->Finish();
    fs::rename(dir_ + "/" + Name(t) + ".partial", dir_ + "/" + Name(t));
    for (const nlohmann::json& line : done.lines) manifest_->Append(line);
  }
  std::string dir_, prefix_;
  long size_, total_;
  Manifest* manifest_;
  std::mutex mutex_;
  std::map<long, State> open_;
};

// Progress on stderr: a redrawn bar on a terminal, a plain line every 10 s otherwise.
class Progress {
 public:
  Progress(long total, bool quiet) : total_(total), quiet_(quiet), tty_(isatty(2)), t0_(Clock::now()) {
    if (!quiet_) thread_ = std::thread([this] { Loop(); });
  }
  ~Progress() { Stop(); }
  void Done(long n = 1) { done_ += n; }
  void Stop() {
    {
      std::lock_guard<std::mutex> lock(m_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) {
      thread_.join();
      Print(true);
    }
  }

 private:
  void Loop() {
    std::unique_lock<std::mutex> lock(m_);
    while (!cv_.wait_for(lock, std::chrono::milliseconds(tty_ ? 250 : 10000), [this] { return stop_; })) Print(false);
  }
  void Print(bool last) {
    const double s = std::chrono::duration<double>(Clock::now() - t0_).count();
    const long d = done_;
    const double rate = s > 0 ? d / s : 0;
    const double eta = rate > 0 ? (total_ - d) / rate : 0;
    char line[160];
    if (tty_) {
      const int width = 30, filled = total_ ? static_cast<int>(width * d / total_) : width;
      std::string bar(filled, '=');
      bar.resize(width, ' ');
      std::snprintf(line, sizeof line, "\r[%s] %ld/%ld  %.1f pairs/s  ETA %.0f s   ", bar.c_str(), d, total_, rate, eta);
      std::fputs(line, stderr);
      if (last) std::fputs("\n", stderr);
    } else {
      std::snprintf(line, sizeof line, "progress: %ld/%ld pairs, %.1f pairs/s, ETA %.0f s\n", d, total_, rate, eta);
      std::fputs(line, stderr);
    }
    std::fflush(stderr);
  }
  long total_;
  bool quiet_, tty_;
  Clock::time_point t0_;
  std::atomic<long> done_{0};
  std::mutex m_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace

Shard Shard::Parse(const std::string& text) {
  Shard s;
  char slash = 0;
  if (std::sscanf(text.c_str(), "%d%c%d", &s.index, &slash, &s.count) != 3 || slash != '/' || s.count < 1 ||
      s.index < 0 || s.index >= s.count)
    throw Error("--shard: expected i/n with 0 <= i < n, got '" + text + "'");
  return s;
}

Shard Shard::FromEnvironment(int count) {
  const char* slurm_id = std::getenv("SLURM_ARRAY_TASK_ID");
  const char* slurm_n = std::getenv("SLURM_ARRAY_TASK_COUNT");
  if (slurm_id && slurm_n) return Parse(std::string(slurm_id) + "/" + slurm_n);
  const char* k8s = std::getenv("JOB_COMPLETION_INDEX");
  if (k8s) {
    if (count < 1) throw Error("JOB_COMPLETION_INDEX is set: give the job's completions with --shard-count N");
    return Parse(std::string(k8s) + "/" + std::to_string(count));
  }
  return {};
}

bool Shard::Contains(const std::string& stem) const {
  return count <= 1 || HashString(stem) % static_cast<uint64_t>(count) == static_cast<uint64_t>(index);
}

std::string Shard::Suffix() const {
  if (count <= 1) return "";
  char s[48];
  std::snprintf(s, sizeof s, "-shard-%05d-of-%05d", index, count);
  return s;
}

std::string ManifestName(const Shard& s) { return "manifest" + s.Suffix() + ".jsonl"; }
std::string FailuresName(const Shard& s) { return "failures" + s.Suffix() + ".jsonl"; }

void InstallStopHandlers() {
  std::signal(SIGINT, OnStopSignal);
  std::signal(SIGTERM, OnStopSignal);
}

RunSummary RunDataset(const std::vector<InputItem>& all_items, const SceneLoader& load, const RunOptions& o,
                      const std::string& out) {
  const auto t0 = Clock::now();
  g_stop = false;
  RunSummary summary;
  std::vector<InputItem> items;
  for (const InputItem& it : all_items)
    if (o.shard.Contains(it.stem)) items.push_back(it);

  // The output folder; an existing dataset is continued only on request.
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out)) throw FileError(out, "cannot create output folder (" + ec.message() + ")");
  const std::string manifest_path = out + "/" + ManifestName(o.shard);
  if (!o.resume && !o.overwrite && fs::exists(manifest_path) && fs::file_size(manifest_path) > 0)
    throw FileError(out, "already holds a dataset (" + ManifestName(o.shard) +
                             "); pass --resume to continue it or --overwrite to start again");
  SampleWriter probe(out, o.writer);  // checks that the folder is writable
  Manifest manifest(manifest_path, o.resume);

  // Debris of interrupted samples of this shard: anything not recorded in the manifest.
  const bool tar = o.writer.layout == Layout::kWebDataset;
  // shard-TTTTTT.tar, or shard-IIIII-of-NNNNN-TTTTTT.tar for shard I of N.
  const std::string tar_prefix = o.shard.count > 1 ? o.shard.Suffix().substr(1) + "-" : "shard-";
  std::unique_ptr<TarShards> shards;
  const long total = static_cast<long>(items.size()) * o.pairs_per_image;
  if (tar) shards = std::make_unique<TarShards>(out, tar_prefix, std::max(1, o.tar_shard_size), total, &manifest);
  if (o.resume) {
    std::set<std::string> mine;
    for (const InputItem& it : items)
      for (int p = 0; p < o.pairs_per_image; ++p) mine.insert(SampleId(it.stem, p));
    auto id_of = [](std::string name) {
      for (const char* ext : {".partial", ".png", ".flo", ".pfm"})
        if (name.size() > strlen(ext) && name.compare(name.size() - strlen(ext), strlen(ext), ext) == 0)
          name.resize(name.size() - strlen(ext));
      return name;
    };
    std::vector<fs::path> debris;
    for (auto e = fs::recursive_directory_iterator(out, ec); e != fs::recursive_directory_iterator(); e.increment(ec)) {
      const std::string name = e->path().filename().string();
      const bool partial = name.size() > 8 && name.ends_with(".partial");
      if (tar) {
        if (partial && shards->IsOurs(name)) debris.push_back(e->path());
        continue;
      }
      const std::string id = id_of(name);
      if (mine.count(id) && (partial || !manifest.Done(id))) {
        debris.push_back(e->path());
        if (e->is_directory()) e.disable_recursion_pending();
      }
    }
    for (const fs::path& p : debris) fs::remove_all(p, ec);
  }
  if (tar && !o.resume) {  // a fresh start: this shard's old tars go
    for (const auto& e : fs::directory_iterator(out, ec))
      if (shards->IsOurs(e.path().filename().string())) fs::remove(e.path(), ec);
  }
  if (tar && o.resume) {
    // A complete tar must hold exactly the samples its ordinals name now (the input list must not
    // have changed), and all of its lines must be in the manifest.
    std::map<std::string, std::string> shard_of_line;
    for (const nlohmann::json& j : ReadManifestFile(manifest_path))
      if (j.contains("shard")) shard_of_line[j["id"].get<std::string>()] = j["shard"].get<std::string>();
    for (long t = 0; t < shards->Tars(); ++t) {
      if (!shards->Complete(t)) continue;
      bool missing = false;
      for (long ord = t * o.tar_shard_size; ord < std::min(total, (t + 1) * o.tar_shard_size); ++ord) {
        const std::string id = SampleId(items[ord / o.pairs_per_image].stem, static_cast<int>(ord % o.pairs_per_image));
        const auto f = shard_of_line.find(id);
        if (f != shard_of_line.end() && f->second != shards->Name(t))
          throw FileError(out, "the input list changed since this webdataset run started (" + id + " is in " + f->second +
                                   ", expected " + shards->Name(t) + "); start a new run with --overwrite");
        missing |= f == shard_of_line.end();
      }
      if (missing) shards->RecoverLines(t);
    }
  }

  // What is left to do: (input index, pairs to make).
  struct Todo {
    size_t index;
    std::vector<int> pairs;
  };
  std::vector<Todo> todo;
  for (size_t i = 0; i < items.size(); ++i) {
    Todo t{i, {}};
    for (int p = 0; p < o.pairs_per_image; ++p) {
      const long ordinal = static_cast<long>(i) * o.pairs_per_image + p;
      const bool done = tar ? o.resume && shards->Complete(ordinal / std::max(1, o.tar_shard_size))
                            : manifest.Done(SampleId(items[i].stem, p));
      if (done) {
        ++summary.skipped;
      } else {
        t.pairs.push_back(p);
      }
    }
    if (!t.pairs.empty()) todo.push_back(std::move(t));
  }

  // failures.jsonl is made on the first failure. On resume, the earlier failures of inputs that
  // are retried go; those of inputs that are not (in a tar shard that was completed without them)
  // stay, and still count.
  const std::string failures_path = out + "/" + FailuresName(o.shard);
  std::string kept_failures;
  long kept_count = 0;
  if (o.resume && fs::exists(failures_path)) {
    std::set<std::string> retried;
    for (const Todo& t : todo) retried.insert(items[t.index].image);
    const std::vector<unsigned char> bytes = ReadFileBytes(failures_path);
    std::string line;
    for (unsigned char c : bytes) {
      if (c != '\n') {
        line.push_back(static_cast<char>(c));
        continue;
      }
      try {
        const nlohmann::json j = nlohmann::json::parse(line);
        if (!retried.count(j.at("path").get<std::string>())) {
          kept_failures += line + "\n";
          ++kept_count;
        }
      } catch (const nlohmann::json::exception&) {  // a line cut short by a crash
      }
      line.clear();
    }
  }
  fs::remove(failures_path, ec);
  std::FILE* failures = nullptr;
  if (kept_count > 0) {
    failures = std::fopen(failures_path.c_str(), "wb");
    if (!failures) throw FileError(failures_path, "cannot write");
    std::fputs(kept_failures.c_str(), failures);
    std::fflush(failures);
  }
  std::mutex failures_mutex;
  std::atomic<long> written{0}, failed{kept_count}, short_objects{0}, fill_adjusted{0};
  std::atomic<bool> abort{false};
  std::atomic<size_t> next{0};
  std::mutex time_mutex;
  auto record_failure = [&](const InputItem& it, const std::string& stage, const std::string& message) {
    nlohmann::json j = {{"path", it.image}, {"depth", it.depth}, {"stage", stage}, {"message", message}};
    const std::string line = Dump(j) + "\n";
    {
      std::lock_guard<std::mutex> lock(failures_mutex);
      if (!failures) failures = std::fopen(failures_path.c_str(), "wb");
      if (failures) {
        std::fputs(line.c_str(), failures);
        std::fflush(failures);
      }
    }
    if (!o.quiet) std::cerr << "\nflowanything: failed (" << stage << "): " << message << "\n";
    const long f = ++failed;
    if (o.max_failures >= 0 && f > o.max_failures) abort = true;
  };

  const int cores = NumThreads();
  const int workers = std::max(1, std::min<int>(o.workers > 0 ? o.workers : cores, static_cast<int>(todo.size())));
  // W workers share the cores: each renders with cores / W threads, so the total never exceeds them.
  const int inner = std::max(1, cores / workers);
  Progress progress(total - summary.skipped, o.quiet);
  std::exception_ptr fatal;
  std::mutex fatal_mutex;
  auto worker = [&] {
   try {
    ScopedThreadCount threads(inner);
    SampleWriter writer(out, o.writer);
    double load_ms = 0, render_ms = 0, write_ms = 0;
    for (size_t k = next++; k < todo.size() && !g_stop && !abort; k = next++) {
      const Todo& t = todo[k];
      const InputItem& it = items[t.index];
      std::string stage = "load";
      size_t made = 0;  // pairs of this input handed on
      try {
        auto ts = Clock::now();
        const LoadedScene scene = load(it);
        load_ms += MsSince(ts);
        for (size_t n = 0; n < t.pairs.size(); ++n) {
          if (g_stop) break;
          const int p = t.pairs[n];
          SampleInfo info;
          info.id = SampleId(scene.stem, p);
          info.source = scene.image_path;
          info.depth_source = scene.depth_source;
          info.seed = SampleSeed(o.seed, scene.stem, p);
          info.pair_index = p;
          info.intrinsics = scene.scene->intrinsics();
          info.planes = scene.planes;
          info.depth_kind = scene.depth_kind;
          info.p_min = scene.scene->depth().p_min;
          info.p_max = scene.scene->depth().p_max;
          stage = "render";
          ts = Clock::now();
          const Pair pair = scene.scene->Sample(info.seed);
          render_ms += MsSince(ts);
          if (static_cast<int>(pair.segments.size()) - 1 < pair.objects_requested) ++short_objects;
          if (pair.fill.redraws > 0 || pair.fill.motion_scale < 1) ++fill_adjusted;
          stage = "write";
          ts = Clock::now();
          EncodedSample sample = writer.Encode(pair, info, scene.img1_png);
          const long ordinal = static_cast<long>(t.index) * o.pairs_per_image + p;
          if (tar) {
            shards->Add(ordinal, std::move(sample));
          } else {
            writer.WriteFiles(sample);
            manifest.Append(sample.line);
          }
          write_ms += MsSince(ts);
          ++made;
          ++written;
          progress.Done();
        }
      } catch (const std::exception& e) {
        record_failure(it, stage, e.what());
        // The pairs not made: account for them (a tar shard waits for every ordinal in it).
        if (tar)
          for (size_t n = made; n < t.pairs.size(); ++n)
            shards->Fail(static_cast<long>(t.index) * o.pairs_per_image + t.pairs[n]);
      }
    }
    std::lock_guard<std::mutex> lock(time_mutex);
    summary.load_ms += load_ms;
    summary.render_ms += render_ms;
    summary.write_ms += write_ms;
   } catch (...) {  // a failure outside any one input (e.g. the manifest cannot be written): stop all
    std::lock_guard<std::mutex> lock(fatal_mutex);
    if (!fatal) fatal = std::current_exception();
    abort = true;
   }
  };
  std::vector<std::thread> pool;
  for (int i = 1; i < workers; ++i) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  progress.Stop();
  if (failures) std::fclose(failures);
  if (fatal) std::rethrow_exception(fatal);
  summary.written = written;
  summary.failed = failed;
  summary.short_of_objects = short_objects;
  summary.fill_adjusted = fill_adjusted;
  summary.interrupted = g_stop;
  summary.aborted = abort;
  summary.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return summary;
}

}  // namespace fa
