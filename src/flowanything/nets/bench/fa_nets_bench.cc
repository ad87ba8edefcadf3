// fa_nets_bench: ms per image pair and peak RSS of the native networks (random weights), and
// checkpoint save/load times. Plain main; prints one line per measurement.
//
//   fa_nets_bench [--models raft,raft-small,sea-raft-s,flowformer++] [--sizes 368x496,440x1024] [--threads 1,2]
//                 [--runs 3] [--on-demand] [--checkpoint FILE ...]
//   fa_nets_bench --save-dir DIR [--models ...]   saves each model's random weights (.pth + .safetensors)
//   fa_nets_bench --convert IN OUT                 reads a checkpoint and writes it (.pth or .safetensors)
#include <sys/resource.h>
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
  std::string save_dir;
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
