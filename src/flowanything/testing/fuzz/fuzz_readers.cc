// fa_fuzz: an in-process, deterministic fuzz loop over every reader of untrusted bytes (flow files
// .flo .pfm .npy KITTI .png, manifest lines via ReadJsonLines + ManifestRecord::FromJson, tar
// shards via ReadTar). Each iteration mutates a valid seed file (bit flips, interesting bytes and
// 32-bit values, insertions, deletions, truncation, block copies) and runs the reader. A reader
// may throw fa::Error (bad input, named); anything else (another exception, a crash, and under
// FLOWANYTHING_SANITIZE=ON any ASan/UBSan report) is a finding and makes the exit status 1.
//
//   fa_fuzz [--seconds S] [--iterations N] [--seed K] [--reader flo|pfm|npy|kitti|manifest|tar]
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/manifest_record.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

struct Rng {
  uint64_t s;
  uint64_t Next() {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
  }
  size_t Below(size_t n) { return n ? static_cast<size_t>(Next() % n) : 0; }
};

void Mutate(std::vector<unsigned char>& b, Rng& r) {
  static const uint32_t interesting[] = {0u, 1u, 0x7Fu, 0x80u, 0xFFu, 0x7FFFu, 0x8000u, 0xFFFFu, 0x10000u,
                                         0x7FFFFFFFu, 0x80000000u, 0xFFFFFFFFu, 16384u, 16385u, 100000u};
  const int steps = 1 + static_cast<int>(r.Below(4));
  for (int k = 0; k < steps; ++k) {
    switch (r.Below(8)) {
      case 0:
        if (!b.empty()) b[r.Below(b.size())] ^= static_cast<unsigned char>(1u << r.Below(8));
        break;
      case 1:
        if (!b.empty()) b[r.Below(b.size())] = static_cast<unsigned char>(interesting[r.Below(5)]);
        break;
      case 2:
        if (b.size() >= 4) {
          const uint32_t v = interesting[r.Below(sizeof interesting / sizeof *interesting)];
          const size_t at = r.Below(b.size() - 3);
          if (r.Below(2)) std::memcpy(&b[at], &v, 4);
          else for (int i = 0; i < 4; ++i) b[at + i] = static_cast<unsigned char>(v >> (24 - 8 * i));
        }
        break;
      case 3: b.insert(b.begin() + static_cast<long>(r.Below(b.size() + 1)), static_cast<unsigned char>(r.Next())); break;
      case 4:
        if (!b.empty()) b.erase(b.begin() + static_cast<long>(r.Below(b.size())));
        break;
      case 5: b.resize(r.Below(b.size() + 1)); break;
      case 6:
        if (b.size() > 8) {  // copy a block elsewhere
          const size_t from = r.Below(b.size()), to = r.Below(b.size());
          const size_t n = std::min({r.Below(64) + 1, b.size() - from, b.size() - to});
          std::memmove(&b[to], &b[from], n);
        }
        break;
      case 7:
        if (!b.empty()) b[r.Below(b.size())] = static_cast<unsigned char>("0123456789-.eE,:\"{}[]\n \t"[r.Below(24)]);
        break;
    }
  }
}

struct Target {
  std::string name, ext;
  std::vector<unsigned char> seed;
  std::function<void(const std::string& path, const std::vector<unsigned char>& bytes)> run;
  long execs = 0, errors = 0, findings = 0;
};

std::vector<Target> Targets(const std::string& dir) {
  cv::Mat2f flow(7, 9);
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x) flow(y, x) = cv::Vec2f(0.5f * x - 2, 0.25f * y + 1);
  cv::Mat1b valid(flow.size(), uchar(1));
  valid(2, 3) = 0;
  std::vector<Target> t;
  t.push_back({"flo", ".flo", EncodeFlo(flow, valid), [](const std::string& p, const auto&) { ReadFlowFile(p); }});
  t.push_back({"pfm", ".pfm", EncodePfmFlow(flow, valid), [](const std::string& p, const auto&) { ReadFlowFile(p); }});
  t.push_back({"npy", ".npy", EncodeNpyFlow(flow, valid),
               [](const std::string& p, const std::vector<unsigned char>& b) { DecodeNpyFlow(b, p); }});
  t.push_back({"kitti", ".png", EncodeKittiFlow(flow, valid), [](const std::string& p, const auto&) { ReadFlowFile(p); }});
  {
    const std::string line =
        R"({"id":"a_000","source":"a.png","depth":"a.pfm","depth_kind":"depth","seed":7,"pair":0,"width":9,"height":7,)"
        R"("intrinsics":{"fx":10,"fy":10,"cx":4.5,"cy":3.5},"R":[1,0,0,0,1,0,0,0,1],"t":[0.1,0,0],"planes":64,)"
        R"("disparity_range":[0.1,1],"files":{"img1":"a_000/img1.png","flow":"a_000/flow.flo"},"objects":0,)"
        R"("segments":[{"label":0,"instance":0,"area":63,"R":[1,0,0,0,1,0,0,0,1],"t":[0,0,0]}]})"
        "\n";
    std::string text = line + line;
    t.push_back({"manifest", ".jsonl", std::vector<unsigned char>(text.begin(), text.end()),
                 [](const std::string& p, const auto&) {
                   for (const JsonLine& l : ReadJsonLines(p, JsonLinesMode::kStrict))
                     ManifestRecord::FromJson(l.value, p + ": line " + std::to_string(l.number));
                 }});
  }
  {
    const std::string seed_tar = dir + "/seed.tar";
    {
      TarWriter w(seed_tar);
      w.Add("a_000.img1.png", std::vector<unsigned char>(700, 3));
      w.Add("a_000.flow.flo", EncodeFlo(flow, valid));
      w.Finish();
    }
    t.push_back({"tar", ".tar", ReadFileBytes(seed_tar), [](const std::string& p, const auto&) { ReadTar(p); }});
  }
  return t;
}

int Main(int argc, char** argv) {
  double seconds = 10;
  long iterations = -1;
  uint64_t seed = 1;
  std::string only;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--seconds") seconds = std::atof(argv[i + 1]);
    else if (a == "--iterations") iterations = std::atol(argv[i + 1]);
    else if (a == "--seed") seed = std::strtoull(argv[i + 1], nullptr, 10);
    else if (a == "--reader") only = argv[i + 1];
    else {
      std::fprintf(stderr, "usage: fa_fuzz [--seconds S] [--iterations N] [--seed K] [--reader NAME]\n");
      return 2;
    }
  }
  // Inputs go through files (the readers take paths): in memory (/dev/shm) when there is one.
  std::error_code ec;
  const std::filesystem::path base =
      std::filesystem::is_directory("/dev/shm", ec) && ::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : std::filesystem::temp_directory_path();
  const std::string dir = (base / ("fa-fuzz-" + std::to_string(::getpid()))).string();
  std::filesystem::create_directories(dir);
  std::vector<Target> targets = Targets(dir);
  if (!only.empty()) std::erase_if(targets, [&](const Target& t) { return t.name != only; });
  if (targets.empty()) {
    std::fprintf(stderr, "fa_fuzz: no reader named '%s'\n", only.c_str());
    return 2;
  }
  // The seeds themselves must read.
  for (Target& t : targets) {
    const std::string p = dir + "/seed" + t.ext;
    WriteFileBytes(p, t.seed);
    t.run(p, t.seed);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const double per_target = seconds / static_cast<double>(targets.size());
  for (Target& t : targets) {
    Rng r{seed * 0x9E3779B97F4A7C15ull + std::hash<std::string>()(t.name)};
    const auto start = std::chrono::steady_clock::now();
    const std::string p = dir + "/input" + t.ext;
    for (long i = 0;; ++i) {
      if (iterations >= 0 ? i >= iterations
                          : (i % 64 == 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > per_target))
        break;
      std::vector<unsigned char> b = t.seed;
      Mutate(b, r);
      WriteFileBytes(p, b);
      ++t.execs;
      try {
        t.run(p, b);
      } catch (const Error&) {
        ++t.errors;
      } catch (const std::exception& e) {
        ++t.findings;
        const std::string keep = dir + "/finding-" + t.name + "-" + std::to_string(t.findings) + t.ext;
        WriteFileBytes(keep, b);
        std::fprintf(stderr, "fa_fuzz: %s: not an fa::Error: %s (input kept: %s)\n", t.name.c_str(), e.what(), keep.c_str());
      }
    }
  }
  long findings = 0;
  std::printf("%-9s %10s %10s %9s\n", "reader", "execs", "rejected", "findings");
  for (const Target& t : targets) {
    std::printf("%-9s %10ld %10ld %9ld\n", t.name.c_str(), t.execs, t.errors, t.findings);
    findings += t.findings;
  }
  std::printf("%.1f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  if (findings == 0) std::filesystem::remove_all(dir);
  return findings ? 1 : 0;
}

}  // namespace
}  // namespace fa

int main(int argc, char** argv) { return fa::Main(argc, argv); }
