// Dataset runs through the CLI: thread-count independence, kill-and-resume, SIGINT, shards,
// failures, tar shards.
#include "flowanything/controllers/runner.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/manifest.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/scene/demo_scene.h"
#include "flowanything/testing/test_data.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

using testing::MakeTempDir;
using testing::RunCliBinary;

// n photos with metric depth: a textured wall, a textured box at a depth that varies per photo.
struct Folder {
  std::string images, depths;
};
Folder MakeFolder(int n, int w, int h) {
  Folder f{MakeTempDir("run-img"), MakeTempDir("run-dep")};
  for (int i = 0; i < n; ++i) {
    cv::Mat3b img = MakeTexture(w, h, 100 + i);
    cv::Mat1f z(h, w, 9.f);
    const cv::Rect box(w / 4 + i % 5 * 4, h / 4, w / 3, h / 2);
    MakeTexture(w, h, 200 + i)(box).copyTo(img(box));
    z(box).setTo(2.f + 0.3f * i);
    char stem[32];
    std::snprintf(stem, sizeof stem, "photo%02d", i);
    WritePng(f.images + "/" + stem + ".png", img);
    WritePfm(f.depths + "/" + stem + ".pfm", z);
  }
  return f;
}

std::map<std::string, std::vector<unsigned char>> Files(const std::string& dir, bool skip_manifests = true) {
  std::map<std::string, std::vector<unsigned char>> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), dir).string();
    if (skip_manifests && rel.find("manifest") != std::string::npos) continue;
    out[rel] = ReadFileBytes(e.path().string());
  }
  return out;
}

std::set<std::string> ManifestLines(const std::string& path) {
  std::set<std::string> s;
  for (const auto& j : ReadManifestFile(path)) s.insert(j.dump());
  return s;
}

bool HasPartial(const std::string& dir) {
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().string().find(".partial") != std::string::npos) return true;
  return false;
}

// Starts the CLI with `args` (split on spaces) and returns its pid.
pid_t Spawn(const std::string& args) {
  std::vector<std::string> parts = {FA_CLI_PATH};
  std::stringstream ss(args);
  for (std::string p; ss >> p;) parts.push_back(p);
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv;
    for (auto& p : parts) argv.push_back(p.data());
    argv.push_back(nullptr);
    freopen("/dev/null", "w", stderr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

int Wait(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// Waits until `path` exists (the run has started writing); false after 20 s.
bool WaitForFile(const std::string& path) {
  for (int i = 0; i < 2000; ++i) {
    if (fs::exists(path)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

std::string Args(const Folder& f, const std::string& out) {
  return "generate --images " + f.images + " --depths " + f.depths + " --depth-kind depth --pairs-per-image 2 --seed 3 -q --out " + out;
}

TEST(Runner, ResultsDoNotDependOnTheThreadCount) {
  const Folder f = MakeFolder(6, 160, 120);
  const std::string a = MakeTempDir("thr1"), b = MakeTempDir("thr2");
  ASSERT_EQ(RunCliBinary(Args(f, a) + " --threads 1"), 0);
  ASSERT_EQ(RunCliBinary(Args(f, b) + " --threads 2 --workers 2"), 0);
  EXPECT_EQ(Files(a), Files(b));
  EXPECT_EQ(Files(a).size(), 6u * 2 * 6);
  // The manifest too, byte for byte: lines come in input and pair order, whoever finished first.
  EXPECT_EQ(ReadFileBytes(a + "/manifest.jsonl"), ReadFileBytes(b + "/manifest.jsonl"));
  // An existing dataset is not overwritten by accident.
  std::string err;
  EXPECT_NE(RunCliBinary(Args(f, a), &err), 0);
  EXPECT_NE(err.find("--resume"), std::string::npos) << err;
}

// Webdataset tars too: members in sample order and tars' lines in tar order, so tars and
// manifest are the same bytes at any thread count.
TEST(Runner, TarShardsDoNotDependOnTheThreadCount) {
  const Folder f = MakeFolder(5, 160, 120);
  const std::string a = MakeTempDir("tar1"), b = MakeTempDir("tar3");
  ASSERT_EQ(RunCliBinary(Args(f, a) + " --layout webdataset --shard-size 4 --threads 1"), 0);
  ASSERT_EQ(RunCliBinary(Args(f, b) + " --layout webdataset --shard-size 4 --threads 3 --workers 3"), 0);
  const auto tars = Files(a);
  EXPECT_EQ(tars, Files(b));
  int n = 0;
  for (const auto& [name, bytes] : tars) n += name.ends_with(".tar");
  EXPECT_EQ(n, 3) << "10 samples in tars of 4";
  EXPECT_EQ(ReadFileBytes(a + "/manifest.jsonl"), ReadFileBytes(b + "/manifest.jsonl"));
}

TEST(Runner, PairsOfOnePhotoShareTheWorkersWithTheSameResult) {
  const Folder f = MakeFolder(1, 160, 120);
  const std::string a = MakeTempDir("one1"), b = MakeTempDir("one2");
  const std::string args = "generate --images " + f.images + " --depths " + f.depths +
                           " --depth-kind depth --pairs-per-image 7 --seed 5 -q --out ";
  ASSERT_EQ(RunCliBinary(args + a + " --threads 1"), 0);
  ASSERT_EQ(RunCliBinary(args + b + " --threads 3 --workers 3"), 0);
  EXPECT_EQ(Files(a), Files(b));
  EXPECT_EQ(Files(a).size(), 7u * 6);
  EXPECT_EQ(ReadFileBytes(a + "/manifest.jsonl"), ReadFileBytes(b + "/manifest.jsonl"));
  const auto lines = ReadManifestFile(b + "/manifest.jsonl");
  ASSERT_EQ(lines.size(), 7u);
  for (int p = 0; p < 7; ++p) EXPECT_EQ(lines[p]["pair"].get<int>(), p) << "lines in pair order";
}

TEST(Runner, KillAndResumeReproducesTheUninterruptedRun) {
  const Folder f = MakeFolder(12, 320, 240);
  const std::string ref = MakeTempDir("ref");
  ASSERT_EQ(RunCliBinary(Args(f, ref)), 0);
  const auto want = Files(ref);
  const auto want_lines = ManifestLines(ref + "/manifest.jsonl");
  int interrupted = 0;
  for (int delay_ms : {0, 150, 400, 800}) {
    const std::string out = MakeTempDir("kill");
    const pid_t pid = Spawn(Args(f, out));
    ASSERT_TRUE(WaitForFile(out + "/manifest.jsonl"));
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    kill(pid, SIGKILL);
    const int rc = Wait(pid);
    interrupted += rc != 0;
    ASSERT_EQ(RunCliBinary(Args(f, out) + " --resume"), 0) << "delay " << delay_ms;
    EXPECT_FALSE(HasPartial(out)) << "delay " << delay_ms;
    EXPECT_EQ(Files(out), want) << "delay " << delay_ms;
    EXPECT_EQ(ManifestLines(out + "/manifest.jsonl"), want_lines) << "delay " << delay_ms;
  }
  EXPECT_GE(interrupted, 2) << "most kills must land while the run is going";
}

TEST(Runner, KillAndResumeOfTarShardsGivesTheSameTars) {
  const Folder f = MakeFolder(10, 320, 240);
  const std::string tar_args = " --layout webdataset --shard-size 4 --threads 1";
  const std::string ref = MakeTempDir("tref");
  ASSERT_EQ(RunCliBinary(Args(f, ref) + tar_args), 0);
  const auto want = Files(ref);
  for (int delay_ms : {100, 500}) {
    const std::string out = MakeTempDir("tkill");
    const pid_t pid = Spawn(Args(f, out) + tar_args);
    ASSERT_TRUE(WaitForFile(out + "/manifest.jsonl"));
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    kill(pid, SIGKILL);
    Wait(pid);
    ASSERT_EQ(RunCliBinary(Args(f, out) + tar_args + " --resume"), 0);
    EXPECT_FALSE(HasPartial(out));
    EXPECT_EQ(Files(out), want) << "delay " << delay_ms;  // one worker: the same member order, the same bytes
    EXPECT_EQ(ManifestLines(out + "/manifest.jsonl"), ManifestLines(ref + "/manifest.jsonl"));
  }
}

TEST(Runner, SigintStopsWithAConsistentManifest) {
  const Folder f = MakeFolder(12, 320, 240);
  const std::string out = MakeTempDir("int");
  const pid_t pid = Spawn(Args(f, out));
  ASSERT_TRUE(WaitForFile(out + "/manifest.jsonl"));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(pid, SIGINT);
  const int rc = Wait(pid);
  EXPECT_TRUE(rc == 130 || rc == 0) << rc;
  EXPECT_FALSE(HasPartial(out));
  for (const auto& j : ReadManifestFile(out + "/manifest.jsonl"))
    for (const auto& [role, path] : j["files"].items()) EXPECT_TRUE(fs::exists(out + "/" + path.get<std::string>())) << path;
  ASSERT_EQ(RunCliBinary(Args(f, out) + " --resume"), 0);
  EXPECT_EQ(ReadManifestFile(out + "/manifest.jsonl").size(), 24u);
}

TEST(Runner, ShardsTogetherEqualTheFullRunAndMergeFindsMissingOnes) {
  const Folder f = MakeFolder(9, 160, 120);
  const std::string full = MakeTempDir("full"), sharded = MakeTempDir("sharded"), partial = MakeTempDir("part");
  ASSERT_EQ(RunCliBinary(Args(f, full)), 0);
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(RunCliBinary(Args(f, sharded) + " --shard " + std::to_string(i) + "/3"), 0);
    if (i != 1) {
      ASSERT_EQ(RunCliBinary(Args(f, partial) + " --shard " + std::to_string(i) + "/3"), 0);
    }
  }
  EXPECT_EQ(Files(sharded), Files(full));
  ASSERT_EQ(RunCliBinary("merge " + sharded), 0);
  EXPECT_EQ(ManifestLines(sharded + "/manifest.jsonl"), ManifestLines(full + "/manifest.jsonl"));
  std::string err;
  EXPECT_NE(RunCliBinary("merge " + partial, &err), 0);
  EXPECT_NE(err.find("missing shard(s) 1 of 3"), std::string::npos) << err;
  // The shard is also taken from Slurm's environment.
  const std::string slurm = MakeTempDir("slurm");
  ASSERT_EQ(std::system(("SLURM_ARRAY_TASK_ID=1 SLURM_ARRAY_TASK_COUNT=3 " + std::string(FA_CLI_PATH) + " " +
                          Args(f, slurm) + " 2> /dev/null").c_str()),
            0);
  EXPECT_EQ(ManifestLines(slurm + "/manifest-shard-00001-of-00003.jsonl"),
            ManifestLines(sharded + "/manifest-shard-00001-of-00003.jsonl"));
}

TEST(Runner, BadFilesAreRecordedAndTheRunGoesOn) {
  const Folder f = MakeFolder(3, 160, 120);
  const std::string good_png = f.images + "/photo00.png";
  const auto png = ReadFileBytes(good_png);
  WriteFileBytes(f.images + "/zero.png", "", 0);
  WriteFileBytes(f.images + "/truncated.png", png.data(), png.size() / 3);
  WriteFileBytes(f.images + "/text.jpg", "this is not a jpeg\n", 19);
  WritePng(f.images + "/tiny.png", cv::Mat3b(1, 1, cv::Vec3b(1, 2, 3)));
  // A PNG whose header claims 100000 x 100000 pixels.
  auto huge = png;
  const unsigned char dims[8] = {0, 1, 0x86, 0xA0, 0, 1, 0x86, 0xA0};
  std::copy(dims, dims + 8, huge.begin() + 16);
  WriteFileBytes(f.images + "/huge.png", huge);
  for (const char* stem : {"zero", "truncated", "text", "tiny", "huge"})
    fs::copy_file(f.depths + "/photo00.pfm", f.depths + "/" + std::string(stem) + ".pfm");
  fs::remove(f.depths + "/photo02.pfm");  // and a photo without depth
  const std::string out = MakeTempDir("bad");
  EXPECT_NE(RunCliBinary(Args(f, out)), 0);
  EXPECT_EQ(ReadManifestFile(out + "/manifest.jsonl").size(), 4u);  // photo00 and photo01, 2 pairs each
  std::set<std::string> failed;
  std::ifstream fl(out + "/failures.jsonl");
  for (std::string line; std::getline(fl, line);) {
    const auto j = nlohmann::json::parse(line);
    failed.insert(fs::path(j["path"].get<std::string>()).filename().string());
    EXPECT_EQ(j["stage"], "load");
    EXPECT_FALSE(j["message"].get<std::string>().empty());
  }
  EXPECT_EQ(failed, (std::set<std::string>{"zero.png", "truncated.png", "text.jpg", "tiny.png", "huge.png", "photo02.png"}));
  EXPECT_FALSE(HasPartial(out));
  // --max-failures stops early.
  const std::string out2 = MakeTempDir("bad2");
  std::string err;
  EXPECT_NE(RunCliBinary(Args(f, out2) + " --max-failures 0 --threads 1", &err), 0);
  EXPECT_NE(err.find("max-failures"), std::string::npos) << err;
}

TEST(Runner, TarShardsListExtractAndDecode) {
  const Folder f = MakeFolder(4, 160, 120);
  const std::string out = MakeTempDir("wds");
  ASSERT_EQ(RunCliBinary(Args(f, out) + " --layout webdataset --shard-size 3"), 0);
  std::vector<std::string> tars;
  for (const auto& e : fs::directory_iterator(out))
    if (e.path().extension() == ".tar") tars.push_back(e.path().string());
  std::sort(tars.begin(), tars.end());
  ASSERT_EQ(tars.size(), 3u);  // 8 samples in shards of 3
  const std::string x = MakeTempDir("untar");
  int samples = 0;
  for (const std::string& t : tars) {
    ASSERT_EQ(std::system(("tar -tf " + t + " > /dev/null && tar -xf " + t + " -C " + x).c_str()), 0) << t;
    for (const auto& [name, data] : ReadTar(t)) {
      const std::string ext = fs::path(name).extension().string();
      if (ext == ".png") {
        EXPECT_FALSE(cv::imdecode(data, cv::IMREAD_UNCHANGED).empty()) << name;
      } else if (ext == ".flo") {
        WriteFileBytes(x + "/check.flo", data);
        EXPECT_EQ(ReadFlo(x + "/check.flo").size(), cv::Size(160, 120));
      } else if (ext == ".json") {
        const auto j = nlohmann::json::parse(std::string(data.begin(), data.end()));
        EXPECT_EQ(j["shard"], fs::path(t).filename().string());
        ++samples;
      } else {
        ADD_FAILURE() << "unexpected member " << name;
      }
    }
  }
  EXPECT_EQ(samples, 8);
  EXPECT_TRUE(fs::exists(x + "/photo00_000.img1.png"));
  EXPECT_EQ(ReadManifestFile(out + "/manifest.jsonl").size(), 8u);
}

TEST(Runner, ResumeKeepsFailuresItDoesNotRetry) {
  const Folder f = MakeFolder(3, 160, 120);
  WriteFileBytes(f.images + "/broken.png", "not a png", 9);
  fs::copy_file(f.depths + "/photo00.pfm", f.depths + "/broken.pfm");
  for (const std::string layout : {"samples", "webdataset"}) {
    const std::string out = MakeTempDir("keepfail");
    const std::string args = Args(f, out) + " --layout " + layout + " --shard-size 100";
    EXPECT_EQ(RunCliBinary(args), 1);
    // Samples: the broken input is retried (and fails again). Tars: its shard is complete, so it is
    // not retried, and its failure stays on record; either way the status says something failed.
    EXPECT_EQ(RunCliBinary(args + " --resume"), 1) << layout;
    std::ifstream fl(out + "/failures.jsonl");
    int n = 0;
    for (std::string line; std::getline(fl, line);) n += line.find("broken.png") != std::string::npos;
    EXPECT_EQ(n, 1) << layout;
  }
}

}  // namespace
}  // namespace fa
