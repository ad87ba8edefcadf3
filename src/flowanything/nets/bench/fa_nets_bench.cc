// fa_nets_bench: ms per image pair and peak RSS of the native networks (random weights), and
// checkpoint save/load times. Plain main; prints one line per measurement.
//
//   fa_nets_bench [--models raft,raft-small,sea-raft-s,flowformer++] [--sizes 368x496,440x1024] [--threads 1,2]
//                 [--runs 3] [--on-demand] [--checkpoint FILE ...] [--profile PREFIX]
//   fa_nets_bench --lookup [--sizes ..] [--threads ..] [--runs N]   the all-pairs window lookup alone
//                 (RAFT's 4 levels, radius 4, C = 256): the fused inference lookup against
//                 grid_sample per level (the path autograd takes), ms per lookup and CPU ms
//   --profile PREFIX writes one more (untimed) pass per setting as a Chrome trace,
//   PREFIX-MODEL-HxW-tN.json (LibTorch's profiler; tools/bench/profile_ops.py sums it per op)
//   fa_nets_bench --save-dir DIR [--models ...]   saves each model's random weights (.pth + .safetensors)
//   fa_nets_bench --convert IN OUT                 reads a checkpoint and writes it (.pth or .safetensors)
#include <sys/resource.h>
#include <torch/csrc/autograd/profiler_legacy.h>
#include <torch/torch.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "flowanything/nets/checkpoint.h"
#include "flowanything/nets/corr.h"
#include "flowanything/nets/flow_ops.h"
#include "flowanything/nets/flow_net.h"

namespace {

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep)) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

// Peak resident set size (VmHWM) in MiB; ResetPeak() restarts it (Linux clear_refs 5).
double PeakRssMiB() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}
void ResetPeak() {
  std::ofstream f("/proc/self/clear_refs");
  f << "5";
}

// CPU time of the whole process (all threads), ms.
double CpuMs() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return (u.ru_utime.tv_sec + u.ru_stime.tv_sec) * 1e3 + (u.ru_utime.tv_usec + u.ru_stime.tv_usec) / 1e3;
}

double Ms(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> models = {"raft", "raft-small", "sea-raft-s"};
  std::vector<std::string> sizes = {"368x496", "440x1024"};
  std::vector<int> threads = {1, 2};
  std::vector<std::string> checkpoints;
  int runs = 3;
  bool on_demand = false;
  std::string save_dir, profile;
  bool lookup = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "missing value after %s\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--models") {
      models = Split(next(), ',');
    } else if (a == "--sizes") {
      sizes = Split(next(), ',');
    } else if (a == "--threads") {
      threads.clear();
      for (const auto& t : Split(next(), ',')) threads.push_back(std::stoi(t));
    } else if (a == "--runs") {
      runs = std::stoi(next());
    } else if (a == "--on-demand") {
      on_demand = true;
    } else if (a == "--checkpoint") {
      checkpoints.push_back(next());
    } else if (a == "--lookup") {
      lookup = true;
    } else if (a == "--profile") {
      profile = next();
    } else if (a == "--save-dir") {
      save_dir = next();
    } else if (a == "--convert") {
      const std::string in = next(), out = next();
      const auto sd = fa::nets::ReadCheckpoint(in);
      if (out.size() > 12 && out.compare(out.size() - 12, 12, ".safetensors") == 0) {
        fa::nets::WriteSafetensors(sd, out);
      } else {
        fa::nets::WritePth(sd, out);
      }
      std::printf("converted %s (%zu tensors) -> %s\n", in.c_str(), sd.entries.size(), out.c_str());
      return 0;
    } else {
      std::fprintf(stderr, "usage: %s [--models a,b] [--sizes HxW,..] [--threads 1,2] [--runs N] [--on-demand] "
                           "[--checkpoint FILE]...\n", argv[0]);
      return 2;
    }
  }
  torch::manual_seed(0);
  if (!save_dir.empty()) {
    for (const auto& model : models) {
      auto net = fa::nets::MakeFlowNet(model);
      for (const char* ext : {".pth", ".safetensors"}) {
        const std::string path = save_dir + "/" + model + ext;
        fa::nets::SaveWeights(*net, path);
        std::printf("saved %s\n", path.c_str());
      }
    }
    return 0;
  }
  if (lookup) {
    for (const auto& size : sizes) {
      const auto hw = Split(size, 'x');
      const int64_t h = std::stoll(hw.at(0)) / 8, w = std::stoll(hw.at(1)) / 8;
      for (int th : threads) {
        torch::set_num_threads(th);
        const auto f1 = torch::randn({1, 256, h, w}), f2 = torch::randn({1, 256, h, w});
        const auto coords = fa::nets::CoordsGrid(1, h, w, f1.options()) + torch::randn({1, 2, h, w}) * 4;
        for (const bool grad : {false, true}) {
          const auto a = grad ? f1.clone().requires_grad_(true) : f1;
          const fa::nets::CorrBlock corr(a, f2, 4, 4, fa::nets::CorrPyramid::kPoolVolume, fa::nets::CorrImpl::kAllPairs);
          corr(coords);  // warm-up
          double ms = 0, cpu = 0;
          for (int r = 0; r < runs; ++r) {
            const double c0 = CpuMs();
            auto t0 = std::chrono::steady_clock::now();
            auto out = corr(coords);
            auto t1 = std::chrono::steady_clock::now();
            ms += Ms(t0, t1);
            cpu += CpuMs() - c0;
          }
          std::printf("lookup %5lldx%-5lld threads %d %-26s: %8.2f ms per lookup, %8.2f CPU ms (mean of %d)\n",
                      static_cast<long long>(h * 8), static_cast<long long>(w * 8), th,
                      grad ? "grid_sample (autograd)" : "fused (inference)", ms / runs, cpu / runs, runs);
        }
      }
    }
    return 0;
  }
  std::printf("# fa_nets_bench: libtorch %s, random weights, eval mode, no grad; SEA-RAFT at scale 0\n",
              TORCH_VERSION);
  for (const auto& model : models) {
    auto net = fa::nets::MakeFlowNet(model);
    net->eval();
    // Checkpoint save/load round trip with this model's size.
    const std::string tmp = (std::filesystem::temp_directory_path() / ("fa_nets_bench_" + model + ".pth")).string();
    auto t0 = std::chrono::steady_clock::now();
    fa::nets::SaveWeights(*net, tmp);
    auto t1 = std::chrono::steady_clock::now();
    fa::nets::LoadWeights(*net, tmp);
    auto t2 = std::chrono::steady_clock::now();
    std::printf("%-11s checkpoint %.1f MB: save %.1f ms, load %.1f ms (read + parse + copy)\n", model.c_str(),
                static_cast<double>(std::filesystem::file_size(tmp)) / 1e6, Ms(t0, t1), Ms(t1, t2));
    std::filesystem::remove(tmp);
    for (const auto& size : sizes) {
      const auto hw = Split(size, 'x');
      const int64_t h = std::stoll(hw.at(0)), w = std::stoll(hw.at(1));
      const auto img1 = torch::rand({1, 3, h, w}) * 255;
      const auto img2 = torch::rand({1, 3, h, w}) * 255;
      for (int th : threads) {
        fa::nets::EstimateOptions eo;
        eo.threads = th;
        eo.scale = 0;
        eo.corr = on_demand ? fa::nets::CorrImpl::kOnDemand : fa::nets::CorrImpl::kAllPairs;
        ResetPeak();
        fa::nets::Estimate(*net, img1, img2, eo);  // warm-up
        double best = 1e300, total = 0;
        for (int r = 0; r < runs; ++r) {
          auto a = std::chrono::steady_clock::now();
          fa::nets::Estimate(*net, img1, img2, eo);
          auto b = std::chrono::steady_clock::now();
          best = std::min(best, Ms(a, b));
          total += Ms(a, b);
        }
        std::printf("%-11s %5lldx%-5lld threads %d iters %2d corr %-9s: %8.1f ms/pair (mean of %d), best %8.1f ms, "
                    "peak RSS %7.1f MiB\n",
                    model.c_str(), static_cast<long long>(h), static_cast<long long>(w), th, net->DefaultIters(),
                    on_demand ? "on-demand" : "all-pairs", total / runs, runs, best, PeakRssMiB());
        std::fflush(stdout);
        if (!profile.empty()) {
          const std::string file = profile + "-" + model + "-" + size + "-t" + std::to_string(th) + ".json";
          {
            torch::autograd::profiler::RecordProfile guard(file);
            fa::nets::Estimate(*net, img1, img2, eo);
          }
          std::printf("profile %s\n", file.c_str());
        }
      }
    }
  }
  for (const auto& path : checkpoints) {
    auto t0 = std::chrono::steady_clock::now();
    const auto sd = fa::nets::ReadCheckpoint(path);
    auto t1 = std::chrono::steady_clock::now();
    std::printf("read %s: %zu tensors in %.1f ms\n", path.c_str(), sd.entries.size(), Ms(t0, t1));
  }
  return 0;
}
