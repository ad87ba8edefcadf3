#include "flowanything/controllers/runner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <filesystem>
#include <mutex>
#include <new>
#include <thread>

#include "flowanything/controllers/failure_log.h"
#include "flowanything/controllers/sample_sink.h"
#include "flowanything/dataset/manifest.h"
#include "flowanything/util/dir_lock.h"
#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"
#include "flowanything/util/rng.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// Makes sure the folder exists, locks it for the whole run (returned) and, unless resuming or
// overwriting, checks that it holds no dataset.
std::unique_ptr<DirLock> PrepareFolder(const std::string& out, const RunOptions& o) {
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out)) throw FileError(out, "cannot create output folder (" + ec.message() + ")");
  auto lock = std::make_unique<DirLock>(out);
  const std::string manifest = out + "/" + ManifestName(o.shard);
  if (!o.resume && !o.overwrite && fs::exists(manifest) && fs::file_size(manifest) > 0)
    throw FileError(out, "already holds a dataset (" + ManifestName(o.shard) +
                             "; " + FieldRef("resume") + " continues it, " + FieldRef("overwrite") + " starts again)");
  return lock;
}

SampleInfo InfoFor(const LoadedScene& scene, uint64_t run_seed, int pair) {
  SampleInfo info;
  info.id = SampleId(scene.stem, pair);
  info.source = scene.image_path;
  info.depth_source = scene.depth_source;
  info.seed = SampleSeed(run_seed, scene.stem, pair);
  info.pair_index = pair;
  info.intrinsics = scene.scene->intrinsics();
  info.planes = scene.planes;
  info.depth_kind = scene.depth_kind;
  info.p_min = scene.scene->depth().p_min;
  info.p_max = scene.scene->depth().p_max;
  return info;
}

// The failure message of an input that ran out of memory in `stage` (load, render, write).
std::string OutOfMemory(const InputItem& it, const std::string& stage) {
  const char* doing = stage == "load" ? "loading" : stage == "render" ? "rendering" : "writing";
  return it.image + ": out of memory while " + doing + " (try a lower " + FieldRef("max_megapixels") + " or a smaller photo)";
}

}  // namespace

void RunOptions::Check() const {
  writer.Check();
  if (workers < 0 || workers > 4096)
    throw OptionError("workers", ": must be in 0..4096 (0: one per thread), got " + std::to_string(workers));
  if (pairs_per_image < 1 || pairs_per_image > 1000000)
    throw OptionError("pairs_per_image", ": must be in 1..1000000, got " + std::to_string(pairs_per_image));
  if (max_failures < -1) throw OptionError("max_failures", ": must be >= -1 (-1: never stop), got " + std::to_string(max_failures));
  if (tar_shard_size < 1) throw OptionError("shard_size", ": must be >= 1, got " + std::to_string(tar_shard_size));
  if (resume && overwrite) throw OptionError("resume", ": cannot be combined with overwrite");
}

RunSummary RunDataset(const std::vector<InputItem>& inputs, const SceneLoader& load, const RunOptions& o,
                      const std::string& out, const RunHooks& hooks) {
  o.Check();
  const auto t0 = Clock::now();
  auto stop = [&] { return hooks.stop_requested && hooks.stop_requested(); };
  RunSummary summary;

  const bool tar = o.writer.layout == Layout::kWebDataset;
  CheckUniqueStems(inputs, tar);  // before anything is written: all inputs, every shard's
  const std::unique_ptr<DirLock> lock = PrepareFolder(out, o);
  const PlanOptions po{o.writer.layout, o.pairs_per_image, o.resume, o.shard, o.tar_shard_size};
  const RunPlan plan = MakeRunPlan(inputs, po, ScanRunFolder(out, o.shard));
  SampleWriter probe(out, o.writer);  // checks that the folder is writable
  Manifest manifest(out + "/" + ManifestName(o.shard), o.resume);
  std::error_code ec;
  for (const std::string& d : plan.debris) fs::remove_all(out + "/" + d, ec);
  // The work, in the run's order: one task per pair to make, (todo index, pair index).
  std::vector<std::pair<size_t, int>> tasks;
  std::vector<long> expected;  // their ordinals, in the run's order
  for (size_t k = 0; k < plan.todo.size(); ++k)
    for (int p : plan.todo[k].pairs) {
      tasks.emplace_back(k, p);
      expected.push_back(plan.Ordinal(plan.todo[k].index, p));
    }
  std::unique_ptr<SampleSink> sink;
  if (tar) {
    auto shards = std::make_unique<TarShardSink>(out, plan, &manifest, expected);
    for (long t : plan.tars_to_recover) shards->RecoverLines(t);
    sink = std::move(shards);
  } else {
    sink = std::make_unique<DirectorySink>(out, o.writer, &manifest, std::move(expected));
  }
  FailureLog failures(out + "/" + FailuresName(o.shard), plan.kept_failures);
  summary.skipped = plan.skipped;

  std::atomic<long> written{0}, short_objects{0}, fill_adjusted{0};
  std::atomic<bool> abort{false};
  std::mutex mutex;  // summary times, fatal
  std::exception_ptr fatal;
  // The work is one task per pair, input by input: workers share an input's pairs when there are
  // fewer inputs than workers (one photo, many pairs), and its scene is loaded once, by the first
  // worker to reach it, and freed after its last pair.
  struct Input {
    std::mutex mutex;
    bool loaded = false, failed = false;
    std::shared_ptr<const LoadedScene> scene;
    int remaining = 0;
  };
  std::vector<Input> inputs_state(plan.todo.size());
  for (size_t k = 0; k < plan.todo.size(); ++k) inputs_state[k].remaining = static_cast<int>(plan.todo[k].pairs.size());
  std::atomic<size_t> next{0};
  const int cores = NumThreads();
  const int workers = std::max(1, std::min<int>(o.workers > 0 ? o.workers : cores, static_cast<int>(tasks.size())));
  // W workers share the cores: each renders with cores / W threads, so the total never exceeds them.
  const int inner = std::max(1, cores / workers);
  if (hooks.on_start) hooks.on_start(plan.total - plan.skipped);

  // Pair `ordinal` of an input failed: the input's failure is recorded once, and the pair is
  // accounted for (a tar shard waits for every ordinal in it).
  auto fail = [&](Input& in, const InputItem& it, const std::string& stage, const std::string& what, long ordinal) {
    bool first = false;
    {
      std::lock_guard<std::mutex> l(in.mutex);
      first = !in.failed;
      in.failed = true;
    }
    if (first) {
      if (hooks.on_failure) hooks.on_failure(stage, what);
      const long f = failures.Record(it, stage, SpellFields(what));
      if (o.max_failures >= 0 && f > o.max_failures) abort = true;
    }
    sink->Fail(ordinal);
  };
  auto worker = [&] {
    try {
      ScopedThreadCount threads(inner);
      SampleWriter writer(out, o.writer);
      double load_ms = 0, render_ms = 0, write_ms = 0;
      for (size_t k = next++; k < tasks.size() && !stop() && !abort; k = next++) {
        const auto [ti, p] = tasks[k];
        Input& in = inputs_state[ti];
        const InputItem& it = plan.items[plan.todo[ti].index];
        const long ordinal = plan.Ordinal(plan.todo[ti].index, p);
        std::string stage = "load";
        std::shared_ptr<const LoadedScene> scene;
        try {
          {
            std::lock_guard<std::mutex> l(in.mutex);  // the others on this input wait for its load
            if (!in.loaded) {
              in.loaded = true;
              const auto ts = Clock::now();
              in.scene = std::make_shared<const LoadedScene>(load(it));
              load_ms += MsSince(ts);
            }
            scene = in.failed ? nullptr : in.scene;
          }
          if (scene) {
            const SampleInfo info = InfoFor(*scene, o.seed, p);
            stage = "render";
            auto ts = Clock::now();
            const Pair pair = scene->scene->Sample(info.seed);
            render_ms += MsSince(ts);
            if (static_cast<int>(pair.segments.size()) - 1 < pair.objects_requested) ++short_objects;
            if (pair.fill.redraws > 0 || pair.fill.motion_scale < 1) ++fill_adjusted;
            stage = "write";
            ts = Clock::now();
            sink->Put(ordinal, writer.Encode(pair, info, scene->img1_png));
            write_ms += MsSince(ts);
            ++written;
            if (hooks.on_sample) hooks.on_sample();
          } else {
            stage = "write";  // the input failed already; an error now is the output folder's
            sink->Fail(ordinal);
          }
        } catch (const Error& e) {
          // Writing failed: the output folder is broken (disk full, removed), not this input: stop all.
          if (stage == "write") throw;
          fail(in, it, stage, e.Spelled(FieldRef), ordinal);  // bad input (its FieldRefs kept): recorded, the run goes on
        } catch (const std::bad_alloc&) {  // this photo needs more memory than there is: recorded
          fail(in, it, stage, OutOfMemory(it, stage), ordinal);
        } catch (const cv::Exception& e) {  // OpenCV's allocation failure is one too; other errors are bugs
          if (e.code != cv::Error::StsNoMem) throw;
          fail(in, it, stage, OutOfMemory(it, stage), ordinal);
        }
        scene.reset();
        std::lock_guard<std::mutex> l(in.mutex);
        if (--in.remaining == 0) in.scene.reset();  // its last pair: free the scene
      }
      std::lock_guard<std::mutex> l(mutex);  // (`lock` is the folder's)
      summary.load_ms += load_ms;
      summary.render_ms += render_ms;
      summary.write_ms += write_ms;
    } catch (...) {  // a programming error or a broken output folder: stop all
      std::lock_guard<std::mutex> l(mutex);
      if (!fatal) fatal = std::current_exception();
      abort = true;
    }
  };
  RunWorkers(workers, worker);  // (util/parallel.h; fewer when no thread can be spared)
  if (fatal) {
    try {
      sink->Flush();  // the samples complete on disk keep their lines
    } catch (const std::exception&) {  // the folder is broken already: the first error is the one to report
    }
    std::rethrow_exception(fatal);
  }
  sink->Flush();
  summary.written = written;
  summary.failed = failures.count();
  summary.short_of_objects = short_objects;
  summary.fill_adjusted = fill_adjusted;
  summary.interrupted = stop();
  summary.aborted = abort;
  summary.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return summary;
}

}  // namespace fa
