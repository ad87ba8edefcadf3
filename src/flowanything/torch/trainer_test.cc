// `flowanything train` end to end, through the binary and its LibTorch plugin, on data the tests
// generate with `flowanything generate` (the built-in demo scene): overfitting, kill and resume,
// two processes over Gloo against one, the exported weights read back, and bad input.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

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

#include "flowanything/dataset/jsonl.h"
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

}  // namespace
}  // namespace fa
