// `flowanything bench`: milliseconds per pair by stage on the built-in scene, and peak memory.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>

#include <sys/wait.h>
#include <unistd.h>

#include <opencv2/imgproc.hpp>

#include "flowanything/cli/bench_contention.h"
#include "flowanything/cli/commands.h"
#include "flowanything/cli/option_parsing.h"
#include "flowanything/estimation/flow_method.h"
#include "flowanything/controllers/input_list.h"
#include "flowanything/generator/pair_generator.h"
#include "flowanything/controllers/runner.h"
#include "flowanything/inpaint/inpainter.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/dataset/sample_writer.h"
#include "flowanything/scene/demo_scene.h"
#include "flowanything/util/error.h"
#include "flowanything/util/openmp_wait.h"
#include "flowanything/util/parallel.h"

namespace fa {
namespace {

struct BenchArgs {
  std::vector<std::string> sizes = {"640x480", "1242x375"};
  std::vector<int> threads = {1, 2};
  GeneratorFlags generator;  // --planes, --preset, --objects, --inpaint
  int repeat = 7;
  int dataset = 0;  // > 0: end-to-end runs over a folder of this many photos
  std::vector<std::string> models;  // flow models: ms per pair and peak RSS
  std::string weights;              // their checkpoint (else random weights: the timing is the same)
  std::vector<std::string> model_sizes = {"496x368", "1024x440"};
  bool on_demand_corr = false;
  bool exact = false;
  std::string device = "cpu";  // --model rows: where the network runs
  std::vector<std::string> contention;  // jobs of `--contention` (empty: not that bench)
  std::vector<std::string> wait_policies;  // their waits (empty: ContentionBenchOptions' default)
};

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

double PeakRssMiB() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_maxrss / 1024.0;
}

// End to end over a folder of photos with depth (PNG + PFM): reading, MPI, rendering, inpainting,
// encoding and writing, through the same runner `generate --images` uses.
int RunDatasetBench(const BenchArgs& a) {
  namespace fs = std::filesystem;
  const fs::path root = fs::temp_directory_path() / ("flowanything-dsbench-" + std::to_string(::getpid()));
  const GeneratorOptions o = a.generator.Resolve();
  std::printf("end-to-end: %d photos per size, 1 pair each, objects %d, inpaint %s, preset %s\n", a.dataset,
              o.objects.pick.max_objects, a.generator.inpaint.c_str(), EnumToName(kMotionPresetNames, a.generator.preset));
  std::printf("%-9s %7s %10s %8s %8s %8s %10s\n", "size", "threads", "pairs/s", "load%", "render%", "write%", "ms/pair");
  for (const std::string& s : a.sizes) {
    int w = 0, h = 0;
    if (std::sscanf(s.c_str(), "%dx%d", &w, &h) != 2 || w < 16 || h < 16) throw Error("--sizes: bad size '" + s + "'");
    const fs::path in = root / s;
    fs::create_directories(in / "images");
    fs::create_directories(in / "depths");
    for (int i = 0; i < a.dataset; ++i) {
      const DemoScene d = MakeDemoScene(w, h, i);
      char stem[32];
      std::snprintf(stem, sizeof stem, "img%05d", i);
      WritePng((in / "images" / (std::string(stem) + ".png")).string(), d.image);
      WritePfm((in / "depths" / (std::string(stem) + ".pfm")).string(), d.depth);
    }
    const std::vector<InputItem> items = ListInputs((in / "images").string(), (in / "depths").string());
    const Intrinsics k = Intrinsics::FromHorizontalFov(w, h, 60);
    SceneInputs inputs;
    inputs.depth_kind = DepthKind::kDepth;
    inputs.intrinsics = k;
    const SceneLoader loader = [&](const InputItem& it) {
      return LoadScene({it.image, it.depth, it.mask, it.stem}, inputs, o, ModelSet{});
    };
    for (int t : a.threads) {
      SetNumThreads(t);
      RunOptions ro;
      ro.workers = t;
      const fs::path out = root / (s + "-out-" + std::to_string(t));
      const RunSummary r = RunDataset(items, loader, ro, out.string());
      const double busy = r.load_ms + r.render_ms + r.write_ms;
      std::printf("%-9s %7d %10.2f %8.1f %8.1f %8.1f %10.2f\n", s.c_str(), t, r.PairsPerSecond(), 100 * r.load_ms / busy,
                  100 * r.render_ms / busy, 100 * r.write_ms / busy, 1000.0 / std::max(1e-9, r.PairsPerSecond()));
      std::fflush(stdout);
      std::error_code ec;
      fs::remove_all(out, ec);
    }
  }
  std::error_code ec;
  fs::remove_all(root, ec);
  std::printf("peak RSS: %.1f MiB (load = read photo and depth + MPI build; shares are of worker time)\n", PeakRssMiB());
  return 0;
}

// One row of `bench --model`, in a forked child so that its peak RSS is its own: writes
// {ms per pair, peak RSS MiB, load ms} to `fd`. LibTorch is never loaded in the parent.
void ModelRow(const BenchArgs& a, const std::string& model, int w, int h, int threads, int fd) {
  double out[3] = {-1, -1, -1};
  try {
    FlowMethodOptions o;
    o.model = model;
    o.weights = a.weights;
    o.random_weights = a.weights.empty();
    o.threads = threads;
    o.on_demand_corr = a.on_demand_corr;
    o.exact = a.exact;
    o.device = a.device;
    o.scale = 0;  // time the network at the given size
    const auto t0 = std::chrono::steady_clock::now();
    const std::unique_ptr<FlowMethod> m = MakeFlowMethod(o);
    out[2] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    cv::Mat3b img1(h, w), img2(h, w);
    cv::RNG rng(1);
    rng.fill(img1, cv::RNG::UNIFORM, 0, 256);
    cv::GaussianBlur(img1, img1, cv::Size(0, 0), 3);
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 3, 0, 1, 1);
    cv::warpAffine(img1, img2, shift, img1.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    m->Estimate(img1, img2);  // warm-up
    std::vector<double> ms;
    for (int r = 0; r < std::max(1, a.repeat); ++r) {
      const auto t = std::chrono::steady_clock::now();
      m->Estimate(img1, img2);
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count());
    }
    out[0] = Median(ms);
    out[1] = PeakRssMiB();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "flowanything: bench %s: %s\n", model.c_str(), e.what());
  }
  if (::write(fd, out, sizeof out) != sizeof out) _exit(2);
}

int RunModelBench(const BenchArgs& a) {
  const char* wait = std::getenv(kOpenMpWaitVariable);
  std::printf("flow models (%s weights, %d timed runs after one warm-up, median; each row in its own process; "
              "OMP_WAIT_POLICY=%s; threads %s)\n",
              a.weights.empty() ? "random" : "given", a.repeat, wait ? wait : "unset",
              std::getenv("FLOWANYTHING_FIXED_THREADS") ? "as asked" : "at most as asked, the cores other processes leave");
  std::printf("%-12s %-10s %7s %11s %13s %9s\n", "model", "size", "threads", "ms/pair", "peak_RSS_MiB", "load_ms");
  for (const std::string& model : a.models)
    for (const std::string& s : a.model_sizes) {
      int w = 0, h = 0;
      if (std::sscanf(s.c_str(), "%dx%d", &w, &h) != 2 || w < 16 || h < 16) throw Error("--model-sizes: bad size '" + s + "'");
      for (int t : a.threads) {
        if (t < 1) throw Error("--threads: must be >= 1");
        int fds[2];
        if (::pipe(fds) != 0) throw Error("bench: cannot make a pipe");
        std::fflush(stdout);
        const pid_t pid = ::fork();
        if (pid == 0) {
          ::close(fds[0]);
          ModelRow(a, model, w, h, t, fds[1]);
          _exit(0);
        }
        ::close(fds[1]);
        double out[3] = {-1, -1, -1};
        const bool ok = pid > 0 && ::read(fds[0], out, sizeof out) == sizeof out;
        ::close(fds[0]);
        int status = 0;
        if (pid > 0) ::waitpid(pid, &status, 0);
        if (!ok || out[0] < 0) throw Error("bench: " + model + " at " + s + " failed (see above)");
        std::printf("%-12s %-10s %7d %11.1f %13.1f %9.1f\n", model.c_str(), s.c_str(), t, out[0], out[1], out[2]);
        std::fflush(stdout);
      }
    }
  return 0;
}

int RunBench(const BenchArgs& a) {
  if (!a.contention.empty()) {
    ContentionBenchOptions o;
    o.jobs = a.contention;
    o.threads = a.threads.back();
    if (!a.wait_policies.empty()) o.policies = a.wait_policies;
    return RunContentionBench(o);
  }
  if (!a.models.empty()) return RunModelBench(a);
  if (a.dataset > 0) return RunDatasetBench(a);
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("flowanything-bench-" + std::to_string(::getpid()));
  const GeneratorOptions o = a.generator.Resolve();
  std::printf("objects %d, inpaint %s, preset %s\n", o.objects.pick.max_objects, a.generator.inpaint.c_str(),
              EnumToName(kMotionPresetNames, a.generator.preset));
  std::printf("%-9s %7s %6s %9s %9s %10s %9s %9s %7s\n", "size", "threads", "planes", "mpi_ms", "render_ms", "inpaint_ms",
              "write_ms", "total_ms", "holes%");
  for (const std::string& s : a.sizes) {
    int w = 0, h = 0;
    if (std::sscanf(s.c_str(), "%dx%d", &w, &h) != 2 || w < 16 || h < 16) throw Error("--sizes: bad size '" + s + "'");
    const DemoScene demo = MakeDemoScene(w, h);
    for (int t : a.threads) {
      SetNumThreads(t);
      std::vector<double> mpi, render, inpaint, write, holes;
      for (int r = 0; r < a.repeat; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        ImageScene scene(demo.image, MakeSceneDepth(demo.depth, DepthKind::kDepth, 1.0, "demo"), demo.intrinsics, o,
                         demo.instances);
        const auto t1 = std::chrono::steady_clock::now();
        StageTimes st;
        const Pair pair = scene.Render(scene.MotionFor(1000 + r), &st);
        const auto t2 = std::chrono::steady_clock::now();
        SampleWriter writer((dir / s).string(), WriterOptions{});
        SampleInfo info;
        info.id = "bench";
        writer.Write(pair, info);
        const auto t3 = std::chrono::steady_clock::now();
        mpi.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        render.push_back(st.render_ms);
        inpaint.push_back(st.inpaint_ms);
        write.push_back(std::chrono::duration<double, std::milli>(t3 - t2).count());
        holes.push_back(pair.stats.hole_fraction * 100);
      }
      const double m = Median(mpi), rn = Median(render), ip = Median(inpaint), wr = Median(write);
      double mean_holes = 0;
      for (double percent : holes) mean_holes += percent / holes.size();
      std::printf("%-9s %7d %6d %9.2f %9.2f %10.2f %9.2f %9.2f %7.2f\n", s.c_str(), t, o.planes, m, rn, ip, wr,
                  m + rn + ip + wr, mean_holes);
      std::fflush(stdout);
    }
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  std::printf("peak RSS: %.1f MiB (median of %d runs per row; mpi = MPI build incl. background completion)\n",
              ru.ru_maxrss / 1024.0, a.repeat);
  return 0;
}

}  // namespace

std::function<int()> AddBenchCommand(CLI::App& app) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* c = app.add_subcommand("bench", "Time one pair per stage on the built-in scene (ms, median) and report peak memory");
  c->add_option("--sizes", args->sizes, "WxH sizes")->delimiter(',')->capture_default_str();
  c->add_option("--threads", args->threads, "Thread counts")->delimiter(',')->capture_default_str();
  GeneratorFlags& g = args->generator;
  c->add_option("--planes", g.options.planes, "MPI planes")->capture_default_str();
  c->add_option("--repeat", args->repeat, "Runs per row")->capture_default_str();
  AddEnumOption(c, "--preset", &g.preset, kMotionPresetNames, "Motion preset", "preset");
  c->add_option("--objects", g.options.objects.pick.max_objects, "Moving objects (the demo scene has 3 boxes)")->capture_default_str();
  c->add_option("--inpaint", g.inpaint, "Filler: " + InpainterNames())->capture_default_str();
  c->add_option("--dataset", args->dataset, "End-to-end pairs/s over a made folder of N photos per size (0: per-stage timing)")
      ->capture_default_str();
  c->add_option("--model", args->models, "Flow models to time instead (ms per pair, peak RSS): raft, raft-small, sea-raft-s|m|l, flowformer++, dis-medium, ... (repeatable)");
  c->add_option("--weights", args->weights, "With --model: a checkpoint (default: random weights, the same speed)");
  c->add_option("--model-sizes", args->model_sizes, "With --model: WxH sizes")->capture_default_str();
  c->add_flag("--on-demand-corr", args->on_demand_corr, "With --model: the on-demand correlation");
  c->add_flag("--exact", args->exact, "With --model: exact numerics, bit for bit the official outputs (default: fast numerics, e.g. Winograd convolutions)");
  c->add_option("--device", args->device, "With --model: cpu, cuda, cuda:N or auto")->capture_default_str();
  c->add_option("--contention", args->contention,
                 "Two copies of a job at once against one alone, for each OpenMP wait policy: train, flow (comma list; "
                 "--threads: its last value per process)")
      ->delimiter(',');
  c->add_option("--wait-policies", args->wait_policies,
                 "With --contention: the waits to compare: default (the executable's own), fixed (libgomp's spin, threads "
                 "as asked), PASSIVE, ACTIVE (OMP_WAIT_POLICY) or SPIN=N (GOMP_SPINCOUNT=N) (comma list; default "
                 "default,fixed,PASSIVE)")
      ->delimiter(',');
  return [args] { return RunBench(*args); };
}

}  // namespace fa
