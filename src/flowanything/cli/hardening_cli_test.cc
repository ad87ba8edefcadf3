// Issue #13 through the program as users run it: unbounded reads, photo sizes, the lock on --out,
// numeric flags, webdataset keys, names that are not UTF-8, bad folder entries, -q and errors, and a
// photo over the memory limit.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/dir_lock.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

using testing::MakeTempDir;
using testing::RunCliBinary;

std::string ReadText(const std::string& path) {
  const std::vector<unsigned char> b = ReadFileBytes(path);
  return std::string(b.begin(), b.end());
}

std::vector<std::string> ManifestIds(const std::string& manifest) {
  std::vector<std::string> ids;
  for (const JsonLine& l : ReadJsonLines(manifest, JsonLinesMode::kStrict)) ids.push_back(l.value["id"].get<std::string>());
  return ids;
}

bool NoDuplicates(const std::vector<std::string>& v) { return std::set<std::string>(v.begin(), v.end()).size() == v.size(); }

std::string Quote(const std::string& s) { return "'" + s + "'"; }

void WritePhoto(const std::string& path, int seed) {
  cv::Mat3b img(48, 64);
  cv::randu(img, cv::Scalar::all(seed), cv::Scalar::all(seed + 100));
  ASSERT_TRUE(cv::imwrite(path, img));
}

// --- 1. reads of FIFOs and devices are refused at once, by every command ---------------------

TEST(HardeningCli, FifoAndDevZeroRefusedByEveryCommand) {
  const std::string d = MakeTempDir("fifo-cli");
  ASSERT_EQ(::mkfifo((d + "/photo.png").c_str(), 0600), 0);
  ASSERT_EQ(::mkfifo((d + "/flow.flo").c_str(), 0600), 0);
  fs::create_directories(d + "/ds");
  ASSERT_EQ(::mkfifo((d + "/ds/manifest.jsonl").c_str(), 0600), 0);
  std::string err;
  for (const std::string& src : {d + "/photo.png", std::string("/dev/zero")}) {
    EXPECT_EQ(RunCliBinary("generate --image " + src + " --out " + d + "/out -q", &err), 1) << err;
    EXPECT_NE(err.find(src + ": is a"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(d + "/out/manifest.jsonl"));
  }
  for (const std::string& src : {d + "/flow.flo", std::string("/dev/zero")}) {
    EXPECT_EQ(RunCliBinary("viz " + src + " --out " + d + "/v.png", &err), 1) << err;
    EXPECT_NE(err.find(src), std::string::npos) << err;
    EXPECT_EQ(RunCliBinary("eval --pred " + src + " --gt " + src, &err), 1) << err;
    EXPECT_NE(err.find(src), std::string::npos) << err;
  }
  EXPECT_FALSE(fs::exists(d + "/v.png"));
  EXPECT_EQ(RunCliBinary("inspect " + d + "/ds", &err), 1) << err;
  EXPECT_NE(err.find(d + "/ds/manifest.jsonl"), std::string::npos) << err;
}

// --- 2. photo sizes from the header ----------------------------------------------------------

TEST(HardeningCli, MaxMegapixelsFromTheHeader) {
  const std::string d = MakeTempDir("mp-cli");
  WriteFileBytes(d + "/wide.png", testing::PngClaimingSize(8000, 8000));
  WriteFileBytes(d + "/huge.png", testing::PngClaimingSize(30000, 30000));
  std::string err;
  EXPECT_EQ(RunCliBinary("generate --image " + d + "/wide.png --out " + d + "/out -q", &err), 1) << err;
  EXPECT_NE(err.find(d + "/wide.png"), std::string::npos) << err;
  EXPECT_NE(err.find("8000x8000"), std::string::npos) << err;
  EXPECT_NE(err.find("--max-megapixels 40"), std::string::npos) << err;
  EXPECT_EQ(RunCliBinary("generate --image " + d + "/huge.png --out " + d + "/out -q --max-megapixels 0", &err), 1) << err;
  EXPECT_NE(err.find("30000x30000"), std::string::npos) << err;
  // A lower limit is the user's: a small photo over it is refused too.
  WritePhoto(d + "/small.png", 1);
  EXPECT_EQ(RunCliBinary("generate --image " + d + "/small.png --out " + d + "/out -q --max-megapixels 0.001", &err), 1) << err;
  EXPECT_NE(err.find("64x48"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(d + "/out/manifest.jsonl"));
}

// --- 3. one run at a time in a folder ----------------------------------------------------------

TEST(HardeningCli, LockedOutputFolderRefusesSecondRun) {
  const std::string ds = MakeTempDir("lock-cli") + "/ds";
  std::string err;
  ASSERT_EQ(RunCliBinary("generate --out " + ds + " --pairs-per-image 2 -q", &err), 0) << err;
  const std::string manifest = ReadText(ds + "/manifest.jsonl");
  EXPECT_FALSE(fs::exists(DirLock::LockPath(ds)));  // a finished run removes its lock file
  {
    // Another run holds the folder (this process: flock locks are per open file, so the child
    // processes below cannot take it).
    const DirLock held(ds);
    const std::string pid = std::to_string(::getpid());
    for (const char* mode : {"--resume", "--overwrite", "--resume --seed 0"}) {
      EXPECT_EQ(RunCliBinary("generate --out " + ds + " --pairs-per-image 2 -q " + std::string(mode), &err), 1) << err;
      EXPECT_NE(err.find("in use by another flowanything run (pid " + pid), std::string::npos) << err;
    }
    EXPECT_EQ(RunCliBinary("generate --out " + ds + "/../ds --pairs-per-image 2 -q --overwrite", &err), 1) << err;
    EXPECT_EQ(RunCliBinary("inpaint " + ds + " --inpaint-command 'cp {image} {out}; true {mask}' -q", &err), 1) << err;
    EXPECT_NE(err.find("pid " + pid), std::string::npos) << err;
    EXPECT_EQ(ReadText(ds + "/manifest.jsonl"), manifest);
  }
  // The dataset is intact; a stale lock file (its run was killed: the kernel dropped the flock,
  // the pid stayed) does not stop the next run.
  EXPECT_EQ(RunCliBinary("inspect " + ds + " --html " + ds + "/../r.html --json " + ds + "/../r.json", &err), 0) << err;
  { std::ofstream(DirLock::LockPath(ds)) << "999999\n"; }
  EXPECT_EQ(RunCliBinary("generate --out " + ds + " --pairs-per-image 3 -q --resume", &err), 0) << err;
  const std::vector<std::string> ids = ManifestIds(ds + "/manifest.jsonl");
  EXPECT_EQ(ids.size(), 3u);
  EXPECT_TRUE(NoDuplicates(ids));
}

TEST(HardeningCli, TwoConcurrentRunsOneRefused) {
  const std::string d = MakeTempDir("lock-two");
  const std::string ds = d + "/ds";
  // The first run in the background; the second starts once the first holds the lock.
  const std::string first = std::string(FA_CLI_PATH) + " generate --out " + ds + " --pairs-per-image 6 -q 2> " + d +
                            "/first.err & echo $! > " + d + "/first.pid; wait";
  const std::string script = d + "/run.sh";
  {
    std::ofstream s(script);
    s << "(" << first << ") &\n"
      << "for i in $(seq 1 400); do [ -s " << ds << "/.flowanything.lock ] && break; sleep 0.01; done\n"
      << FA_CLI_PATH << " generate --out " << ds << " --pairs-per-image 6 -q --resume 2> " << d << "/second.err\n"
      << "echo $? > " << d << "/second.rc\n"
      << "wait\n";
  }
  ASSERT_EQ(std::system(("sh " + script).c_str()), 0);
  const std::string second_err = ReadText(d + "/second.err");
  const int second_rc = std::stoi(ReadText(d + "/second.rc"));
  // The second either found the lock (refused, naming the pid) or, if the first had already
  // finished, resumed a complete dataset. Either way the dataset is whole, without duplicates.
  if (second_rc != 0) {
    EXPECT_EQ(second_rc, 1);
    EXPECT_NE(second_err.find("in use by another flowanything run (pid "), std::string::npos) << second_err;
  }
  const std::vector<std::string> ids = ManifestIds(ds + "/manifest.jsonl");
  EXPECT_EQ(ids.size(), 6u);
  EXPECT_TRUE(NoDuplicates(ids));
  std::string err;
  EXPECT_EQ(RunCliBinary("inspect " + ds + " --html " + d + "/r.html --json " + d + "/r.json", &err), 0) << err;
}

// --- 4. numeric flags checked where parsed -----------------------------------------------------

TEST(HardeningCli, InvalidNumbersRejectedByFlag) {
  const std::string d = MakeTempDir("numbers");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--fov 0", "--fov"},
      {"--fov 180", "--fov"},
      {"--fov nan", "--fov"},
      {"--fov inf", "--fov"},
      {"--motion 1e9,0,0,0,0,0", "--motion"},
      {"--motion nan,0,0,0,0,0", "--motion"},
      {"--motion 0,0,0,0,10,0", "--motion"},
      {"--intrinsics 0,100,32,24", "--intrinsics"},
      {"--intrinsics nan,100,32,24", "--intrinsics"},
      {"--intrinsics 100,100,inf,24", "--intrinsics"},
      {"--threads -1", "--threads"},
      {"--workers -1", "--workers"},
      {"--max-failures -2", "--max-failures"},
      {"--model-threads -1", "--model-threads"},
      {"--planes 1", "--planes"},
      {"--planes 5000", "--planes"},
      {"--pairs-per-image 0", "--pairs-per-image"},
      {"--shard-size 0", "--shard-size"},
      {"--max-fill nan", "--max-fill"},
      {"--max-fill 0", "--max-fill"},
      {"--depth-scale 0", "--depth-scale"},
      {"--depth-scale nan", "--depth-scale"},
      {"--object-scale -1", "--object-scale"},
      {"--object-scale nan", "--object-scale"},
      {"--min-object-area 2", "--min-object-area"},
      {"--close-gap nan", "--close-gap"},
      {"--crack-radius -1", "--crack-radius"},
      {"--max-megapixels -1", "--max-megapixels"},
      {"--max-megapixels nan", "--max-megapixels"},
      {"--range tx:nan,1", "--range"},
      {"--range tx:1,0", "--range"},
      {"--objects 1 --object-motion 1:0,0,0,0,0,99", "--object-motion"},
      {"--seg-score 2", "--seg-score"},
  };
  for (const auto& [flags, flag] : cases) {
    const std::string out = d + "/out";
    std::string err;
    const int rc = RunCliBinary("generate --out " + out + " -q " + flags, &err);
    EXPECT_NE(rc, 0) << flags;
    EXPECT_NE(rc, 3) << flags << ": " << err;
    EXPECT_NE(err.find(flag), std::string::npos) << flags << ": " << err;
    EXPECT_FALSE(fs::exists(out)) << flags;
    fs::remove_all(out);
  }
  // viz --max-flow
  WriteFlo(d + "/f.flo", testing::RandomFlow(8, 6, 2, 1));
  for (const char* v : {"nan", "inf", "-1"}) {
    std::string err;
    EXPECT_EQ(RunCliBinary("viz " + d + "/f.flo --max-flow " + std::string(v) + " --out " + d + "/v.png", &err) != 0, true) << v;
    EXPECT_NE(err.find("--max-flow"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(d + "/v.png"));
  }
  std::string err;
  EXPECT_NE(RunCliBinary("inspect " + d + " --threads -1", &err), 0);
  EXPECT_NE(err.find("--threads"), std::string::npos) << err;
  EXPECT_NE(RunCliBinary("inpaint " + d + " --batch 0 --inpaint-command 'cp {image} {out}; true {mask}'", &err), 0);
  EXPECT_NE(err.find("--batch"), std::string::npos) << err;
}

// --- 5. webdataset keys ------------------------------------------------------------------------

TEST(HardeningCli, WebDatasetKeyCollisionRefused) {
  const std::string d = MakeTempDir("wds-keys");
  fs::create_directories(d + "/photos");
  WritePhoto(d + "/photos/a.x.png", 1);
  WritePhoto(d + "/photos/a_x.png", 2);
  std::string err;
  EXPECT_EQ(RunCliBinary("generate --images " + d + "/photos --layout webdataset --out " + d + "/wds -q", &err), 1) << err;
  EXPECT_NE(err.find("a.x.png"), std::string::npos) << err;
  EXPECT_NE(err.find("a_x.png"), std::string::npos) << err;
  EXPECT_NE(err.find("webdataset key 'a_x_NNN'"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(d + "/wds"));
  // One folder per sample keeps dots: both ids are distinct and both are made.
  ASSERT_EQ(RunCliBinary("generate --images " + d + "/photos --out " + d + "/samples -q", &err), 0) << err;
  const std::vector<std::string> ids = ManifestIds(d + "/samples/manifest.jsonl");
  EXPECT_EQ(std::set<std::string>(ids.begin(), ids.end()), (std::set<std::string>{"a.x_000", "a_x_000"}));
  // Without the collision, the tar holds each member once.
  fs::remove(d + "/photos/a_x.png");
  WritePhoto(d + "/photos/b.png", 3);
  ASSERT_EQ(RunCliBinary("generate --images " + d + "/photos --layout webdataset --out " + d + "/wds -q", &err), 0) << err;
  std::vector<std::string> members;
  for (const auto& e : fs::directory_iterator(d + "/wds"))
    if (e.path().extension() == ".tar")
      for (const auto& [name, bytes] : ReadTar(e.path().string())) members.push_back(name);
  EXPECT_FALSE(members.empty());
  EXPECT_TRUE(NoDuplicates(members));
}

// --- 6. names that are not UTF-8 -----------------------------------------------------------------

TEST(HardeningCli, NonUtf8NameRoundTripsThroughResume) {
  const std::string d = MakeTempDir("utf8");
  fs::create_directories(d + "/photos");
  const std::string bad = d + "/photos/caf\xff.png";
  WritePhoto(bad, 1);
  WritePhoto(d + "/photos/ok.png", 2);
  const std::string ds = d + "/ds";
  std::string err;
  ASSERT_EQ(RunCliBinary("generate --images " + Quote(d + "/photos") + " --pairs-per-image 2 --out " + ds + " -q", &err), 0) << err;
  const std::string manifest = ds + "/manifest.jsonl";
  const std::vector<JsonLine> lines = ReadJsonLines(manifest, JsonLinesMode::kStrict);
  ASSERT_EQ(lines.size(), 4u);
  std::set<std::string> ids;
  for (const JsonLine& l : lines) {
    const std::string id = l.value["id"].get<std::string>();
    ids.insert(id);
    // The manifest's id names the sample's folder on disk, exactly.
    EXPECT_TRUE(fs::is_directory(ds + "/" + id)) << id;
    if (id.starts_with("caf")) {
      EXPECT_EQ(l.value["source"].get<std::string>(), EscapeNonUtf8(bad));
      EXPECT_EQ(UnescapeNonUtf8(l.value["source"].get<std::string>()), bad);
    }
  }
  EXPECT_EQ(ids, (std::set<std::string>{"caf%FF_000", "caf%FF_001", "ok_000", "ok_001"}));
  // A run killed after caf%FF_001's files but before its manifest line: resume makes it once.
  std::string text = ReadText(manifest);
  std::string kept;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (line.find("caf%FF_001") == std::string::npos) kept += line + "\n";
  WriteFileBytes(manifest, kept.data(), kept.size());
  ASSERT_EQ(RunCliBinary("generate --images " + Quote(d + "/photos") + " --pairs-per-image 2 --out " + ds + " -q --resume", &err), 0)
      << err;
  // And a resume of the complete run adds nothing.
  ASSERT_EQ(RunCliBinary("generate --images " + Quote(d + "/photos") + " --pairs-per-image 2 --out " + ds + " -q --resume", &err), 0)
      << err;
  const std::vector<std::string> after = ManifestIds(manifest);
  EXPECT_EQ(after.size(), 4u);
  EXPECT_TRUE(NoDuplicates(after));
  EXPECT_EQ(std::set<std::string>(after.begin(), after.end()), ids);
}

// --- 7. a bad folder entry is a failed input -----------------------------------------------------

TEST(HardeningCli, SymlinkLoopIsARecordedFailure) {
  const std::string d = MakeTempDir("loop");
  fs::create_directories(d + "/photos");
  WritePhoto(d + "/photos/good.png", 1);
  fs::create_symlink("loop.png", d + "/photos/loop.png");  // points at itself
  fs::create_symlink("gone.png", d + "/photos/dangling.png");
  std::string err;
  EXPECT_EQ(RunCliBinary("generate --images " + d + "/photos --out " + d + "/ds -q", &err), 1) << err;
  EXPECT_EQ(err.find("internal"), std::string::npos) << err;
  EXPECT_EQ(ManifestIds(d + "/ds/manifest.jsonl"), std::vector<std::string>{"good_000"});
  const std::vector<JsonLine> failures = ReadJsonLines(d + "/ds/failures.jsonl", JsonLinesMode::kStrict);
  ASSERT_EQ(failures.size(), 2u);
  std::set<std::string> failed;
  for (const JsonLine& l : failures) failed.insert(fs::path(l.value["path"].get<std::string>()).filename().string());
  EXPECT_EQ(failed, (std::set<std::string>{"loop.png", "dangling.png"}));
}

// --- 8. -q never hides an error; type errors in a manifest are errors, not internal -------------

TEST(HardeningCli, QuietStillPrintsAFullDisk) {
  const std::string d = MakeTempDir("full");
  // A file size limit of 64 KiB stands in for a full disk (writes fail with EFBIG; SIGXFSZ ignored).
  const std::string cmd = "sh -c \"trap '' XFSZ; ulimit -f 64; exec " + std::string(FA_CLI_PATH) + " generate --out " + d +
                          "/ds -q --pairs-per-image 2\" > /dev/null 2> " + d + "/err.txt";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1);
  const std::string err = ReadText(d + "/err.txt");
  EXPECT_NE(err.find("flowanything: error: "), std::string::npos) << err;
  EXPECT_NE(err.find("disk full"), std::string::npos) << err;
}

TEST(HardeningCli, ManifestTypeErrorIsNotInternal) {
  const std::string d = MakeTempDir("types");
  const std::string ds = d + "/ds";
  std::string err;
  ASSERT_EQ(RunCliBinary("generate --out " + ds + " -q", &err), 0) << err;
  const std::vector<JsonLine> lines = ReadJsonLines(ds + "/manifest.jsonl", JsonLinesMode::kStrict);
  ASSERT_EQ(lines.size(), 1u);
  const std::string id = lines[0].value["id"].get<std::string>();
  for (const char* field : {"seed", "width", "planes", "pair"}) {
    nlohmann::json j = lines[0].value;
    j[field] = "not a number";
    const std::string text = j.dump() + "\n";
    WriteFileBytes(ds + "/manifest.jsonl", text.data(), text.size());
    EXPECT_EQ(RunCliBinary("inspect " + ds + " --html " + d + "/r.html --json " + d + "/r.json", &err), 1) << field << err;
    EXPECT_EQ(err.find("internal"), std::string::npos) << err;
    EXPECT_NE(err.find(field), std::string::npos) << err;
    EXPECT_EQ(RunCliBinary("viz --dataset " + ds + " --id " + id + " --out " + d + "/v.png", &err), 1) << field << err;
    EXPECT_EQ(err.find("internal"), std::string::npos) << err;
    EXPECT_NE(err.find(field), std::string::npos) << err;
  }
}

// --- 9. a photo too large for the memory there is: a recorded failure, no hang, nothing half-written -

TEST(HardeningCli, PhotoTooLargeForTheMemoryLimitIsARecordedFailure) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "ASan reserves terabytes of address space: a ulimit -v run cannot start under it";
#endif
  const std::string d = MakeTempDir("oom-cli");
  fs::create_directories(d + "/photos");
  WritePhoto(d + "/photos/small.png", 1);
  // 6000 x 4000 (24 MP, under the default --max-megapixels 40), a gradient. It needs
  // over 3 GB of address space; the program itself ~344 MB at main() (of which OpenBLAS 0.3.21's
  // start-up buffer is 128 MiB: below that it never gets to main, docs/hardening.md), the small
  // photo some 40 MB more. A limit of 1 GB leaves the big one out of memory and the small one fine.
  cv::Mat3b big(4000, 6000);
  for (int y = 0; y < big.rows; ++y)
    for (int x = 0; x < big.cols; ++x) big(y, x) = cv::Vec3b(uchar(x * 7), uchar(y * 3), uchar(x + y));
  ASSERT_TRUE(cv::imwrite(d + "/photos/big.png", big));
  big.release();
  const std::string cmd = "sh -c \"ulimit -v 1000000; exec timeout 120 " + std::string(FA_CLI_PATH) + " generate --images " + d +
                          "/photos --out " + d + "/ds\" > /dev/null 2> " + d + "/err.txt";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status));
  const std::string err = ReadText(d + "/err.txt");
  EXPECT_EQ(WEXITSTATUS(status), 1) << err;  // 124: timeout ran out (a hang)
  EXPECT_NE(err.find("big.png: out of memory while "), std::string::npos) << err;
  EXPECT_NE(err.find("--max-megapixels"), std::string::npos) << err;
  EXPECT_EQ(err.find("internal"), std::string::npos) << err;
  EXPECT_EQ(ManifestIds(d + "/ds/manifest.jsonl"), std::vector<std::string>{"small_000"});
  const std::vector<JsonLine> failures = ReadJsonLines(d + "/ds/failures.jsonl", JsonLinesMode::kStrict);
  ASSERT_EQ(failures.size(), 1u);
  EXPECT_NE(failures[0].value["message"].get<std::string>().find("out of memory while "), std::string::npos);
  for (const auto& e : fs::recursive_directory_iterator(d + "/ds")) {
    EXPECT_EQ(e.path().filename().string().find("big"), std::string::npos) << e.path();
    EXPECT_EQ(e.path().string().find(".partial"), std::string::npos) << e.path();
  }
}

}  // namespace
}  // namespace fa
