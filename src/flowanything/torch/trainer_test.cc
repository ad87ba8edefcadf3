// `flowanything train` end to end, through the binary and its LibTorch plugin, on data the tests
// generate with `flowanything generate` (the built-in demo scene): overfitting, kill and resume,
// two processes over Gloo against one, the exported weights read back, bad input, a SEA-RAFT
// training config's fields, and every command of docs/training.md on tiny stand-in folders.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/testing/test_data.h"

namespace fa {
namespace {

namespace fs = std::filesystem;
using testing::MakeTempDir;
using testing::RunCliBinary;

// A generated dataset of `pairs` demo pairs (640x480), made once per process.
std::string DemoData(int pairs) {
  static std::map<int, std::string> made;
  auto it = made.find(pairs);
  if (it != made.end()) return it->second;
  const std::string dir = MakeTempDir("train_data") + "/set";
  std::string err;
  const int rc = RunCliBinary("generate --pairs-per-image " + std::to_string(pairs) + " --out " + dir + " -q", &err);
  EXPECT_EQ(rc, 0) << err;
  made[pairs] = dir;
  return dir;
}

std::vector<nlohmann::json> TrainLines(const std::string& run) {
  std::vector<nlohmann::json> out;
  for (const auto& l : ReadJsonLines(run + "/log.jsonl", JsonLinesMode::kLenient))
    if (l.value.value("kind", "") == "train") out.push_back(l.value);
  return out;
}

// Small, fast settings shared by the tests (RAFT-small, 128x160 crops, 3 iterations, 1 thread).
std::string Small(const std::string& data, const std::string& out, int steps, int batch, int threads = 1) {
  return "train --model raft-small --data " + data + " --out " + out + " --steps " + std::to_string(steps) +
         " --batch " + std::to_string(batch) + " --crop 128,160 --iters 3 --threads " + std::to_string(threads) +
         " --workers 2 -q";
}

pid_t Spawn(const std::string& args, const std::vector<std::string>& env = {}) {
  const pid_t pid = fork();
  if (pid == 0) {
    for (const auto& e : env) putenv(const_cast<char*>(e.c_str()));
    const std::string cmd = std::string(FA_CLI_PATH) + " " + args + " > /dev/null 2>&1";
    execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

int Wait(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return status;
}

bool HavePlugin() {
  std::string err;
  const int rc = RunCliBinary("train --out /nonexistent-dir/x --resume -q", &err);
  return !(rc != 0 && err.find("LibTorch plugin") != std::string::npos);
}

#define FA_REQUIRE_PLUGIN() \
  if (!HavePlugin()) GTEST_SKIP() << "the LibTorch plugin is not built"

TEST(Train, OverfitsAFewGeneratedSamples) {
  FA_REQUIRE_PLUGIN();
  const std::string data = DemoData(2), run = MakeTempDir("overfit") + "/run";
  std::string err;
  ASSERT_EQ(RunCliBinary(Small(data, run, 300, 2, 2) + " --no-augment --lr 4e-4 --wd 1e-5 --log-every 10 "
                                                       "--checkpoint-every 1000",
                         &err),
            0)
      << err;
  const auto lines = TrainLines(run);
  ASSERT_EQ(lines.size(), 30u);
  auto mean_epe = [&](size_t b, size_t e) {
    double s = 0;
    for (size_t i = b; i < e; ++i) s += lines[i]["epe"].get<double>();
    return s / static_cast<double>(e - b);
  };
  const double first = lines[0]["epe"].get<double>(), last = mean_epe(lines.size() - 3, lines.size());
  std::printf("[overfit] raft-small, 2 samples, 300 steps: training EPE %.3f -> %.3f px\n", first, last);
  EXPECT_LT(last, 0.5 * first);
  // The exported weights are official-layout RAFT weights: `flow` reads them back.
  EXPECT_TRUE(fs::exists(run + "/final.pth"));
  const std::string flow = MakeTempDir("overfit_flow") + "/f.flo";
  ASSERT_EQ(RunCliBinary("flow " + data + "/demo_000/img1.png " + data + "/demo_000/img2.png --model raft-small --weights " +
                             run + "/final.pth --out " + flow + " --threads 2",
                         &err),
            0)
      << err;
  EXPECT_TRUE(fs::exists(flow));
}

// train waits passively (util/openmp_wait.h: its thread count stays as asked, for bit-exact runs)
// unless the user chose a wait; the run's description says which wait it runs under.
TEST(Train, WaitsPassivelyUnlessTheUserChose) {
  FA_REQUIRE_PLUGIN();
  const std::string data = DemoData(2);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"env -u OMP_WAIT_POLICY -u GOMP_SPINCOUNT", "1 threads (OMP_WAIT_POLICY=PASSIVE)"},
      {"env -u GOMP_SPINCOUNT OMP_WAIT_POLICY=ACTIVE", "1 threads (OMP_WAIT_POLICY=ACTIVE)"},
      {"env -u OMP_WAIT_POLICY GOMP_SPINCOUNT=1000", "1 threads (OMP_WAIT_POLICY=unset)"}};
  for (const auto& [env, expected] : cases) {
    const std::string dir = MakeTempDir("wait");
    const std::string cmd = env + " " + FA_CLI_PATH + " train --model raft-small --data " + data + " --out " + dir +
                            "/run --steps 1 --batch 1 --crop 128,128 --iters 1 --threads 1 --workers 1 2> " + dir +
                            "/err.txt > /dev/null";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    std::ifstream in(dir + "/err.txt");
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_NE(text.find(expected), std::string::npos) << env << ":\n" << text;
  }
}

TEST(Train, KillAndResumeGiveTheLossesOfAnUninterruptedRun) {
  FA_REQUIRE_PLUGIN();
  const std::string data = DemoData(3), dir = MakeTempDir("resume");
  const std::string a = dir + "/a", b = dir + "/b";
  std::string err;
  ASSERT_EQ(RunCliBinary(Small(data, a, 8, 2) + " --checkpoint-every 2", &err), 0) << err;
  const auto ref = TrainLines(a);
  ASSERT_EQ(ref.size(), 8u);

  // The same run, killed (SIGKILL) once it has logged step 3 (a checkpoint at step 2 exists).
  const pid_t pid = Spawn(Small(data, b, 8, 2) + " --checkpoint-every 2");
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120)) {
    if (fs::exists(b + "/log.jsonl") && TrainLines(b).size() >= 3) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  kill(pid, SIGKILL);
  const int status = Wait(pid);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run ended before it could be killed";
  const size_t logged = TrainLines(b).size();
  ASSERT_LT(logged, 8u);

  ASSERT_EQ(RunCliBinary("train --resume --out " + b + " --threads 1 -q", &err), 0) << err;
  const auto got = TrainLines(b);
  ASSERT_EQ(got.size(), ref.size()) << "each step logged once";
  for (size_t i = 0; i < ref.size(); ++i) {
    EXPECT_EQ(got[i]["step"], ref[i]["step"]);
    EXPECT_EQ(got[i]["loss"].get<double>(), ref[i]["loss"].get<double>()) << "step " << i + 1;
    EXPECT_EQ(got[i]["lr"].get<double>(), ref[i]["lr"].get<double>());
  }
  std::printf("[resume] killed after %zu logged steps; 8 losses after the resume equal the uninterrupted run's\n", logged);
  // The final weights are byte-identical too.
  std::ifstream fa_(a + "/final.pth", std::ios::binary), fb(b + "/final.pth", std::ios::binary);
  const std::string wa((std::istreambuf_iterator<char>(fa_)), {}), wb((std::istreambuf_iterator<char>(fb)), {});
  EXPECT_FALSE(wa.empty());
  EXPECT_TRUE(wa == wb);
}

TEST(Train, TwoProcessesOverGlooEqualOneWithTheDoubledBatch) {
  FA_REQUIRE_PLUGIN();
  const std::string data = DemoData(4), dir = MakeTempDir("ddp");
  const std::string one = dir + "/one", two = dir + "/two";
  std::string err;
  ASSERT_EQ(RunCliBinary(Small(data, one, 3, 4), &err), 0) << err;
  std::mt19937 gen(static_cast<unsigned>(getpid()));
  const std::string port = std::to_string(20000 + gen() % 20000);
  std::vector<pid_t> pids;
  for (int r = 0; r < 2; ++r)
    pids.push_back(Spawn(Small(data, two, 3, 4),
                         {"WORLD_SIZE=2", "RANK=" + std::to_string(r), "MASTER_ADDR=127.0.0.1", "MASTER_PORT=" + port}));
  for (pid_t p : pids) {
    const int st = Wait(p);
    ASSERT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << "rank exit status " << st;
  }
  const auto a = TrainLines(one), b = TrainLines(two);
  ASSERT_EQ(a.size(), 3u);
  ASSERT_EQ(b.size(), 3u);
  for (size_t i = 0; i < a.size(); ++i) {
    const double la = a[i]["loss"].get<double>(), lb = b[i]["loss"].get<double>();
    std::printf("[ddp] step %zu: 1 process batch 4 loss %.7f, 2 processes x 2 loss %.7f\n", i + 1, la, lb);
    EXPECT_NEAR(lb, la, 1e-4 * std::abs(la));
  }
}

TEST(Train, ValidatesOnGeneratedSetsIncludingTarShards) {
  FA_REQUIRE_PLUGIN();
  const std::string dir = MakeTempDir("train_val"), wds = dir + "/wds";
  std::string err;
  ASSERT_EQ(RunCliBinary("generate --pairs-per-image 3 --layout webdataset --out " + wds + " -q", &err), 0) << err;
  // Train on the tar shards too (read in place), validating on them every step at most 2 pairs.
  const std::string run = dir + "/run";
  ASSERT_EQ(RunCliBinary(Small(wds, run, 2, 2) + " --val generated:" + wds + " --val-every 1 --val-max-pairs 2", &err), 0)
      << err;
  std::vector<nlohmann::json> val;
  for (const auto& l : ReadJsonLines(run + "/log.jsonl", JsonLinesMode::kStrict))
    if (l.value.value("kind", "") == "val") val.push_back(l.value);
  ASSERT_EQ(val.size(), 2u);
  for (size_t i = 0; i < val.size(); ++i) {
    EXPECT_EQ(val[i]["step"].get<int>(), static_cast<int>(i) + 1);
    EXPECT_EQ(val[i]["pairs"].get<int>(), 2);
    EXPECT_EQ(val[i]["iters"].get<int>(), 24);  // RAFT's validation protocol, not the training iterations
    const double epe = val[i]["epe"].get<double>();
    EXPECT_TRUE(std::isfinite(epe) && epe > 0) << epe;
  }
  // The config records absolute paths, so that --resume from elsewhere finds the same files.
  const auto cfg = nlohmann::json::parse(std::ifstream(run + "/config.json"));
  EXPECT_EQ(cfg["data"].get<std::string>().rfind("fa:/", 0), 0u) << cfg["data"];
  // A mistyped validation kind is refused by name before training starts.
  EXPECT_EQ(RunCliBinary(Small(wds, dir + "/run2", 1, 2) + " --val things:" + wds, &err), 1);
  EXPECT_NE(err.find("--val"), std::string::npos) << err;
}

// The exported weights are what the official code loads: torch.load gives an OrderedDict with the
// official RAFT-small keys (DataParallel's module.), in the official order.
TEST(Train, ExportedWeightsLoadInPyTorch) {
  FA_REQUIRE_PLUGIN();
  if (std::system("/usr/bin/python3 -c 'import torch' > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 with torch (python3-torch) is not installed";
  const std::string data = DemoData(2), run = MakeTempDir("train_export") + "/run";
  std::string err;
  ASSERT_EQ(RunCliBinary(Small(data, run, 1, 2), &err), 0) << err;
  const std::string keys = std::string(FA_SOURCE_DIR) + "/../shared/data/reference/raft_small_seed0/keys.tsv";
  const std::string script = MakeTempDir("train_export_py") + "/check.py";
  std::ofstream(script) << "import sys, os, collections, torch\n"
                           "sd = torch.load(sys.argv[1])\n"
                           "assert isinstance(sd, collections.OrderedDict), type(sd)\n"
                           "assert len(sd) == 106 and all(k.startswith('module.') for k in sd), list(sd)[:3]\n"
                           "assert all(torch.isfinite(v).all() for v in sd.values())\n"
                           "if os.path.exists(sys.argv[2]):\n"
                           "    ref = [l.split('\\t')[0] for l in open(sys.argv[2]) if l.strip() and not l.startswith('#')]\n"
                           "    assert ref == list(sd), 'key order differs from the official state dict'\n";
  EXPECT_EQ(std::system(("/usr/bin/python3 " + script + " " + run + "/final.pth " + keys).c_str()), 0);
}

TEST(Train, BadInputIsAClearError) {
  FA_REQUIRE_PLUGIN();
  const std::string data = DemoData(2), dir = MakeTempDir("train_bad");
  std::string err;
  // A wrong checkpoint names the file.
  {
    const std::string bogus = dir + "/bogus.pth";
    std::ofstream(bogus) << "not a checkpoint";
    EXPECT_EQ(RunCliBinary(Small(data, dir + "/r1", 2, 2) + " --init " + bogus, &err), 1);
    EXPECT_NE(err.find("bogus.pth"), std::string::npos) << err;
    EXPECT_EQ(err.find("internal"), std::string::npos) << err;
  }
  // A folder that holds a run is refused without --resume; --resume of nothing is refused.
  ASSERT_EQ(RunCliBinary(Small(data, dir + "/r2", 1, 2), &err), 0) << err;
  EXPECT_EQ(RunCliBinary(Small(data, dir + "/r2", 1, 2), &err), 1);
  EXPECT_NE(err.find("--resume"), std::string::npos) << err;
  EXPECT_EQ(RunCliBinary("train --resume --out " + dir + "/none -q", &err), 1);
  EXPECT_NE(err.find("config.json"), std::string::npos) << err;
  // Flags checked by name before anything loads.
  EXPECT_EQ(RunCliBinary(Small(data, dir + "/r3", 1, 2) + " --lr nan", &err), 1);
  EXPECT_NE(err.find("--lr"), std::string::npos) << err;
  EXPECT_EQ(RunCliBinary("train --model raft-small --data " + data + " --out " + dir + "/r4 --crop 100,160 -q", &err), 1);
  EXPECT_NE(err.find("--crop"), std::string::npos) << err;
  EXPECT_EQ(RunCliBinary("train --model raft-small --data bogus:/x --out " + dir + "/r5 -q", &err), 1);
  EXPECT_NE(err.find("--data"), std::string::npos) << err;
  // A config file with an unknown field names the file and the field.
  const std::string cfg = dir + "/cfg.json";
  std::ofstream(cfg) << R"({"model": "raft-small", "lrr": 1})";
  EXPECT_EQ(RunCliBinary("train --config " + cfg + " --out " + dir + "/r6 -q", &err), 1);
  EXPECT_NE(err.find("lrr"), std::string::npos) << err;
  EXPECT_NE(err.find("cfg.json"), std::string::npos) << err;
}

// --precision bf16 runs autocast on the CPU: the same run, losses within 2 % of float32's but not
// equal to them (so autocast is in force), all finite. fp16 without a GPU and a CUDA device in a
// CPU build are refused by name before anything is written.
TEST(Train, Bf16AutocastOnTheCpuAndClearErrorsForFp16AndCuda) {
  FA_REQUIRE_PLUGIN();
  const std::string data = DemoData(2), dir = MakeTempDir("train_precision");
  std::string err;
  ASSERT_EQ(RunCliBinary(Small(data, dir + "/fp32", 3, 2, 2) + " --no-augment", &err), 0) << err;
  ASSERT_EQ(RunCliBinary(Small(data, dir + "/bf16", 3, 2, 2) + " --no-augment --precision bf16", &err), 0) << err;
  const auto a = TrainLines(dir + "/fp32"), b = TrainLines(dir + "/bf16");
  ASSERT_EQ(a.size(), 3u);
  ASSERT_EQ(b.size(), 3u);
  bool any_differs = false;
  for (size_t i = 0; i < 3; ++i) {
    const double la = a[i]["loss"].get<double>(), lb = b[i]["loss"].get<double>();
    EXPECT_TRUE(std::isfinite(lb));
    EXPECT_NEAR(lb, la, 0.02 * std::abs(la)) << "step " << i + 1;
    any_differs |= la != lb;
  }
  EXPECT_TRUE(any_differs) << "bf16 gave float32's losses bit for bit: autocast was not in force";
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(dir + "/bf16/config.json")).value("precision", ""), "bf16");

  EXPECT_EQ(RunCliBinary(Small(data, dir + "/fp16", 1, 2) + " --precision fp16", &err), 1);
  EXPECT_NE(err.find("--precision"), std::string::npos) << err;
  EXPECT_NE(err.find("CUDA"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(dir + "/fp16"));
  // Without CUDA (Debian's LibTorch, or no GPU): one error naming the flag, nothing written. A
  // CUDA build on a GPU machine trains instead.
  if (RunCliBinary(Small(data, dir + "/cuda", 1, 2) + " --device cuda", &err) != 0) {
    EXPECT_NE(err.find("--device"), std::string::npos) << err;
    EXPECT_NE(err.find("no CUDA"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(dir + "/cuda"));
  } else {
    EXPECT_EQ(TrainLines(dir + "/cuda").size(), 1u);
  }
  EXPECT_EQ(RunCliBinary(Small(data, dir + "/gpu", 1, 2) + " --device gpu", &err), 1);
  EXPECT_NE(err.find("'gpu'"), std::string::npos) << err;
}

TEST(Train, ConfigFileEqualsFlagsAndTheRunWritesItsConfig) {
  FA_REQUIRE_PLUGIN();
  const std::string data = DemoData(2), dir = MakeTempDir("train_cfg");
  std::string err;
  ASSERT_EQ(RunCliBinary(Small(data, dir + "/flags", 2, 2) + " --lr 2e-4 --seed 7", &err), 0) << err;
  // The config the first run wrote, used as --config for a second run.
  ASSERT_EQ(RunCliBinary("train --config " + dir + "/flags/config.json --out " + dir + "/cfg -q", &err), 0) << err;
  const auto a = TrainLines(dir + "/flags"), b = TrainLines(dir + "/cfg");
  ASSERT_EQ(a.size(), 2u);
  ASSERT_EQ(b.size(), 2u);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i]["loss"].get<double>(), b[i]["loss"].get<double>());
}

// A SEA-RAFT training config (config/train/*.json schema; our own small values) given as --model
// sets its training fields; a flag given wins over the file.
TEST(Train, SeaRaftTrainingConfigSetsGammaLrAndTheRestButFlagsWin) {
  FA_REQUIRE_PLUGIN();
  const std::string data = DemoData(2), dir = MakeTempDir("train_searaft_cfg");
  const std::string cfg = dir + "/tiny-S.json";
  std::ofstream(cfg) << R"({"name": "tiny-S", "pretrain": "resnet18", "initial_dim": 64, "block_dims": [64, 128, 256],
      "radius": 4, "dim": 128, "num_blocks": 2, "iters": 2, "use_var": true, "var_min": 0, "var_max": 10,
      "image_size": [132, 164], "scale": 0, "batch_size": 2, "epsilon": 1e-8, "lr": 3e-4, "wdecay": 2e-5,
      "clip": 1.0, "gamma": 0.7, "num_steps": 2, "restore_ckpt": null})";
  std::string err;
  ASSERT_EQ(RunCliBinary("train --model " + cfg + " --data " + data + " --out " + dir + "/run --lr 5e-4 --threads 2", &err), 0)
      << err;
  EXPECT_NE(err.find("gamma 0.7"), std::string::npos) << err;  // the run says what it took from the file
  const auto bytes = ReadFileBytes(dir + "/run/config.json");
  const nlohmann::json c = nlohmann::json::parse(bytes.begin(), bytes.end());
  EXPECT_DOUBLE_EQ(c["gamma"].get<double>(), 0.7);
  EXPECT_DOUBLE_EQ(c["wd"].get<double>(), 2e-5);
  EXPECT_DOUBLE_EQ(c["lr"].get<double>(), 5e-4);  // the flag, not the file's 3e-4
  EXPECT_EQ(c["crop"], nlohmann::json::array({132, 164}));  // no multiple of 8: SEA-RAFT pads
  EXPECT_EQ(c["batch"].get<int>(), 2);
  EXPECT_EQ(c["steps"].get<int>(), 2);
  EXPECT_EQ(c["iters"].get<int>(), 2);
  EXPECT_EQ(TrainLines(dir + "/run").size(), 2u);
  // The written config.json given back as --config repeats the run (every field in it is explicit).
  ASSERT_EQ(RunCliBinary("train --config " + dir + "/run/config.json --out " + dir + "/again -q", &err), 0) << err;
  const auto a = TrainLines(dir + "/run"), b = TrainLines(dir + "/again");
  ASSERT_EQ(b.size(), 2u);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i]["loss"].get<double>(), b[i]["loss"].get<double>());
}

// ---- docs/training.md: every command of its code blocks, on tiny stand-ins -----------------------

cv::Mat3b NoiseImage(int w, int h, unsigned seed) {
  cv::Mat3b m(h, w);
  std::mt19937 rng(seed);
  for (auto& p : m) p = cv::Vec3b(rng() & 255, rng() & 255, rng() & 255);
  cv::Mat3b out;
  cv::blur(m, out, cv::Size(5, 5));
  return out;
}

void Png(const std::string& path, unsigned seed) {
  fs::create_directories(fs::path(path).parent_path());
  ASSERT_TRUE(cv::imwrite(path, NoiseImage(192, 160, seed))) << path;
}

void Ppm(const std::string& path, unsigned seed) {
  const cv::Mat3b m = NoiseImage(192, 160, seed);
  std::string b = "P6\n192 160\n255\n";
  b.append(reinterpret_cast<const char*>(m.data), m.total() * 3);
  WriteFileBytes(path, b.data(), b.size());
}

void DenseFlow(const std::string& path) {
  fs::create_directories(fs::path(path).parent_path());
  WriteFlowFile(path, cv::Mat2f(160, 192, cv::Vec2f(1.5f, -0.5f)));
}

void SparseFlow(const std::string& path) {
  fs::create_directories(fs::path(path).parent_path());
  cv::Mat1b valid(160, 192);
  for (int y = 0; y < valid.rows; ++y)
    for (int x = 0; x < valid.cols; ++x) valid(y, x) = (x + y) % 3 == 0;
  WriteKittiFlow(path, cv::Mat2f(160, 192, cv::Vec2f(2.f, 0.5f)), valid);
}

// Two or three pairs of each benchmark kind, in its download layout.
std::map<std::string, std::string> TinyBenchmarks(const std::string& root) {
  std::map<std::string, std::string> d;
  const std::string chairs = root + "/FlyingChairs_release";
  fs::create_directories(chairs + "/data");
  for (int i = 1; i <= 3; ++i) {
    char id[8];
    std::snprintf(id, sizeof id, "%05d", i);
    Ppm(chairs + "/data/" + id + "_img1.ppm", i);
    Ppm(chairs + "/data/" + id + "_img2.ppm", 100 + i);
    DenseFlow(chairs + "/data/" + id + "_flow.flo");
  }
  std::ofstream(chairs + "/FlyingChairs_train_val.txt") << "1\n2\n1\n";  // as the download names it
  d["/data/FlyingChairs_release"] = chairs;
  const std::string things = root + "/FlyingThings3D";
  for (const std::string pass : {"frames_cleanpass", "frames_finalpass"})
    for (int i = 6; i <= 8; ++i) Png(things + "/" + pass + "/TRAIN/A/0000/left/000" + std::to_string(i) + ".png", i);
  for (int i = 6; i <= 8; ++i) {
    const std::string n = "000" + std::to_string(i);
    DenseFlow(things + "/optical_flow/TRAIN/A/0000/into_future/left/OpticalFlowIntoFuture_" + n + "_L.pfm");
    DenseFlow(things + "/optical_flow/TRAIN/A/0000/into_past/left/OpticalFlowIntoPast_" + n + "_L.pfm");
  }
  d["/data/FlyingThings3D"] = things;
  const std::string sintel = root + "/Sintel";
  for (const std::string pass : {"clean", "final"})
    for (int i = 1; i <= 3; ++i) Png(sintel + "/training/" + pass + "/alley_1/frame_000" + std::to_string(i) + ".png", 20 + i);
  for (int i = 1; i <= 2; ++i) DenseFlow(sintel + "/training/flow/alley_1/frame_000" + std::to_string(i) + ".flo");
  d["/data/Sintel"] = sintel;
  const std::string kitti = root + "/KITTI2015";
  for (int i = 0; i < 2; ++i) {
    char id[8];
    std::snprintf(id, sizeof id, "%06d", i);
    Png(kitti + "/training/image_2/" + id + "_10.png", 40 + i);
    Png(kitti + "/training/image_2/" + id + "_11.png", 50 + i);
    SparseFlow(kitti + "/training/flow_occ/" + id + "_10.png");
  }
  d["/data/KITTI2015"] = kitti;
  const std::string hd1k = root + "/HD1K";
  for (int i = 0; i < 3; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "000000_%04d.png", i);
    Png(hd1k + "/hd1k_input/image_2/" + name, 60 + i);
    SparseFlow(hd1k + "/hd1k_flow_gt/flow_occ/" + name);
  }
  d["/data/HD1K"] = hd1k;
  return d;
}

// The `flowanything ...` commands of the ```sh blocks of a Markdown file, continuation lines joined,
// as argument lists (double quotes grouped). Commands run under an environment prefix or srun
// (data-parallel examples) start with another word and are not taken.
std::vector<std::vector<std::string>> DocCommands(const std::string& path) {
  std::ifstream f(path);
  std::vector<std::vector<std::string>> out;
  std::string line, cmd;
  bool in_sh = false;
  while (std::getline(f, line)) {
    if (line.rfind("```", 0) == 0) {
      in_sh = !in_sh && line.rfind("```sh", 0) == 0;
      continue;
    }
    if (!in_sh) continue;
    const bool more = !line.empty() && line.back() == '\\';
    cmd += more ? line.substr(0, line.size() - 1) + " " : line;
    if (more) continue;
    std::vector<std::string> args;
    std::string tok;
    bool quoted = false, any = false;
    for (char ch : cmd) {
      if (ch == '"') quoted = !quoted, any = true;
      else if (ch == '#' && !quoted && tok.empty()) break;  // a comment
      else if (std::isspace(static_cast<unsigned char>(ch)) && !quoted) {
        if (any) args.push_back(tok);
        tok.clear(), any = false;
      } else tok += ch, any = true;
    }
    if (any) args.push_back(tok);
    cmd.clear();
    if (!args.empty() && (args[0] == "flowanything" || args[0] == "./build/flowanything")) {
      args.erase(args.begin());
      out.push_back(args);
    }
  }
  return out;
}

// The Flow-Anything release checkpoints are SEA-RAFT-M state dicts as SEA-RAFT saves them: no
// `module.`, the official SEA-RAFT-M keys. One with random weights (made by `train`) runs through
// the command docs/networks.md gives for them; the preset at scale 0 gives the flow of the official
// config/eval/sintel-M.json that their README runs (when ../shared/ref is present), and loading
// it as another model is one error naming the file.
TEST(ModelZoo, FlowAnythingShapedSeaRaftMLoadsAsDocumented) {
  FA_REQUIRE_PLUGIN();
  const std::string gen = DemoData(2), dir = MakeTempDir("model_zoo");
  std::string err;
  ASSERT_EQ(RunCliBinary("train --model sea-raft-m --data " + gen + " --steps 1 --batch 1 --crop 128,160 --iters 1 --out " +
                             dir + "/fa -q",
                         &err),
            0)
      << err;
  const std::string w = dir + "/fa/final.pth";
  if (std::system("/usr/bin/python3 -c 'import torch' > /dev/null 2>&1") == 0) {
    const std::string script = dir + "/keys.py";
    std::ofstream(script) << "import sys, torch\n"
                             "sd = torch.load(sys.argv[1])\n"
                             "assert len(sd) == 472 and not any(k.startswith('module.') for k in sd), (len(sd), list(sd)[:2])\n"
                             "assert 'fnet.conv1.weight' in sd and 'update_block.refine.0.dwconv.weight' in sd\n";
    EXPECT_EQ(std::system(("/usr/bin/python3 " + script + " " + w).c_str()), 0);
  }
  const std::string pair = gen + "/demo_000/img1.png " + gen + "/demo_000/img2.png";
  ASSERT_EQ(RunCliBinary("flow " + pair + " --model sea-raft-m --scale 0 --weights " + w + " --threads 2 --out " + dir + "/m.flo", &err), 0)
      << err;
  const cv::Mat2f flow = ReadFlowFile(dir + "/m.flo").flow;
  EXPECT_EQ(flow.size(), cv::Size(640, 480));
  EXPECT_TRUE(cv::checkRange(flow));
  const std::string config = std::string(FA_SOURCE_DIR) + "/../shared/ref/SEA-RAFT/config/eval/sintel-M.json";
  if (fs::exists(config)) {
    ASSERT_EQ(RunCliBinary("flow " + pair + " --model " + config + " --weights " + w + " --threads 2 --out " + dir + "/c.flo", &err), 0)
        << err;
    cv::Mat diff;
    cv::absdiff(ReadFlowFile(dir + "/c.flo").flow.reshape(1), flow.reshape(1), diff);
    EXPECT_EQ(cv::countNonZero(diff), 0) << "sea-raft-m --scale 0 and config/eval/sintel-M.json differ";
  }
  EXPECT_EQ(RunCliBinary("flow " + pair + " --model sea-raft-s --weights " + w + " --out " + dir + "/s.flo", &err), 1);
  EXPECT_NE(err.find(w), std::string::npos) << err;
  std::error_code ec;
  fs::remove_all(dir, ec);
}

// A SEA-RAFT config of the official schema (own values, tiny training fields) for `--model
// .../NAME-{S,M,L}.json`: the architecture of that size, 2 steps at 128x160, batch 2. (The
// official files are read-only references outside the repository.)
std::string StandInSeaRaftConfig(const std::string& dir, const std::string& doc_path) {
  const std::string name = fs::path(doc_path).stem().string();
  const char size = name.back();
  const std::string pretrain = size == 'S' ? "resnet18" : "resnet34";
  const int dim = size == 'L' ? 256 : 128, iters = size == 'L' ? 12 : 4;
  const std::string path = dir + "/" + name + ".json";
  std::ofstream(path) << "{\"name\": \"" << name << "\", \"pretrain\": \"" << pretrain
                      << "\", \"initial_dim\": 64, \"block_dims\": [64, 128, 256], \"radius\": 4, \"dim\": " << dim
                      << ", \"num_blocks\": 2, \"iters\": " << iters
                      << ", \"use_var\": true, \"var_min\": 0, \"var_max\": 10, \"image_size\": [128, 160], \"scale\": 0,"
                         " \"batch_size\": 2, \"epsilon\": 1e-8, \"lr\": 2.5e-4, \"wdecay\": 1e-4, \"clip\": 1.0,"
                         " \"gamma\": 0.8, \"num_steps\": 2}";
  return path;
}

// Each command is run with --steps, --batch, --crop and --iters made small (2, 2, 128x160, 2; added where missing),
// the paths replaced by the stand-ins, and --threads 2 --workers 1 --val-max-pairs 1 --val-iters 2
// added. A flag the CLI does not know, a wrong data kind or a missing --init fails it.
TEST(TrainingDocs, EveryTrainingCommandRunsForTwoSteps) {
  FA_REQUIRE_PLUGIN();
  const std::string doc = std::string(FA_SOURCE_DIR) + "/docs/training.md";
  const auto commands = DocCommands(doc);
  const std::string dir = MakeTempDir("training_docs");
  std::map<std::string, std::string> paths = TinyBenchmarks(dir + "/bench");
  const std::string gen = DemoData(2);
  for (const char* p : {"out/set", "out/valset", "/data/fa-set", "/data/fa-kitti"}) paths[p] = gen;
  std::string err;
  // The released SEA-RAFT-M checkpoint of the quick start: random SEA-RAFT-M weights stand in.
  ASSERT_EQ(RunCliBinary("train --model sea-raft-m --data " + gen + " --steps 1 --batch 1 --crop 128,160 --iters 1 --out " +
                             dir + "/released -q",
                         &err),
            0)
      << err;
  paths["Tartan-C-T-TSKH-kitti432x960-M.pth"] = dir + "/released/initial.pth";
  // FlowFormer++'s released things.pth: random FlowFormer++ weights.
  ASSERT_EQ(RunCliBinary("train --model flowformer++ --data " + gen + " --steps 1 --batch 1 --crop 128,160 --iters 1 --out " +
                             dir + "/ffpp -q",
                         &err),
            0)
      << err;
  paths["things.pth"] = dir + "/ffpp/initial.pth";

  int trains = 0;
  for (std::vector<std::string> args : commands) {
    if (args.empty() || args[0] == "generate") continue;  // needs a depth network
    std::string line;
    for (const auto& a : args) line += " " + a;
    SCOPED_TRACE("docs/training.md:" + line);
    std::map<std::string, std::string> named;  // flag -> value as written in the docs
    for (size_t i = 0; i + 1 < args.size(); ++i)
      if (args[i].rfind("--", 0) == 0) named[args[i]] = args[i + 1];
    if (args[0] == "train") {
      ++trains;
      // A recipe names what it trains and for how long: the defaults are those of a quick check.
      EXPECT_TRUE(named.count("--model")) << "no --model (the default is raft-small)";
      EXPECT_TRUE(named.count("--steps")) << "no --steps (the default is 1000)";
      EXPECT_TRUE(named.count("--out"));
    }
    for (size_t i = 0; i < args.size(); ++i) {
      std::string& a = args[i];
      const std::string flag = i > 0 ? args[i - 1] : "";
      if (flag == "--steps" || flag == "--iters") a = "2";
      else if (flag == "--batch") a = "2";
      else if (flag == "--crop") a = "128,160";
      else if (flag == "--model" && a.ends_with(".json")) a = StandInSeaRaftConfig(dir, a);
      else if (a.rfind("runs/", 0) == 0) a = dir + "/" + a;
      else if (a == "a.png" || a == "b.png") a = gen + "/demo_000/img" + (a == "a.png" ? "1" : "2") + ".png";
      else if (a == "ab.flo") a = dir + "/ab.flo";
      else {
        // Longest placeholder first ("/data/fa-set" before "out/set" ...), within mixes too.
        std::vector<std::pair<std::string, std::string>> by_length(paths.begin(), paths.end());
        std::sort(by_length.begin(), by_length.end(), [](auto& x, auto& y) { return x.first.size() > y.first.size(); });
        for (const auto& [from, to] : by_length)
          for (size_t at = a.find(from); at != std::string::npos; at = a.find(from, at + to.size())) a.replace(at, from.size(), to);
      }
    }
    std::string run;
    for (const auto& a : args) run += (run.empty() ? "" : " ") + ("\"" + a + "\"");
    if (args[0] == "train") {
      if (!named.count("--threads")) run += " --threads 2";
      if (!named.count("--iters")) run += " --iters 2";
      if (!named.count("--crop")) run += " --crop 128,160";  // the models' own defaults are large
      if (!named.count("--batch")) run += " --batch 2";
      run += " --workers 1 --val-max-pairs 1 --val-iters 2";
    }
    EXPECT_EQ(RunCliBinary(run, &err), 0) << run << "\n" << err;
    if (args[0] == "train") {
      EXPECT_EQ(err.find("warning"), std::string::npos) << err;  // e.g. chairs without its split file
      if (named.count("--out")) {  // braces: EXPECT_* expands to an if-else
        EXPECT_TRUE(fs::exists(dir + "/" + named["--out"] + "/final.pth")) << named["--out"];
      }
    }
  }
  // The page has the quick start (2), the paper's SEA-RAFT (4), RAFT on KITTI (1), RAFT's stages (4)
  // and FlowFormer++'s (2).
  EXPECT_GE(trains, 13);
  std::error_code ec;
  fs::remove_all(dir, ec);  // about 4 GB of checkpoints
}

}  // namespace
}  // namespace fa
