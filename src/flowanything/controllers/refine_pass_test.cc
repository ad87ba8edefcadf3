// The generative inpainting pass with a stand-in command: only fill-mask pixels change, and a
// killed pass resumes to exactly the files of an uninterrupted one.
#include "flowanything/controllers/refine_pass.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>

#include <opencv2/imgcodecs.hpp>

#include "flowanything/dataset/manifest.h"
#include "flowanything/io/file.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/testing/test_data.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

// A stand-in inpainter in plain Python (no packages): reads the binary PPM image, writes every pixel
// inverted (so pixels outside the mask change too: the pass must discard them). With a third
// argument PATH-N it kills the flowanything process (its nearest such ancestor) after its N-th call.
constexpr const char* kStandIn = R"(import os, sys
def read_ppm(p):
    d = open(p, 'rb').read()
    parts, i = [], 0
    while len(parts) < 4:
        while d[i:i+1].isspace(): i += 1
        j = i
        while not d[j:j+1].isspace(): j += 1
        parts.append(d[i:j]); i = j
    return parts, d[i+1:]
parts, px = read_ppm(sys.argv[1])
open(sys.argv[3], 'wb').write(b'P6\n' + parts[1] + b' ' + parts[2] + b'\n255\n' + bytes(255 - b for b in px))
if len(sys.argv) > 4:
    counter = sys.argv[4] + '.count'
    n = int(open(counter).read()) + 1 if os.path.exists(counter) else 1
    open(counter, 'w').write(str(n))
    if n == int(sys.argv[4].rsplit('-', 1)[1]):
        pid = os.getppid()
        while pid > 1 and open('/proc/%d/comm' % pid).read().strip() != 'flowanything':
            pid = int(open('/proc/%d/stat' % pid).read().rsplit(')', 1)[1].split()[1])
        if pid > 1: os.kill(pid, 9)
)";

std::map<std::string, std::vector<unsigned char>> FilesUnder(const std::string& dir) {
  std::map<std::string, std::vector<unsigned char>> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = ReadFileBytes(e.path().string());
  return out;
}

TEST(InpaintPass, OnlyFillPixelsChangeAndAKilledPassResumes) {
  if (!fs::exists("/usr/bin/python3")) GTEST_SKIP() << "/usr/bin/python3 is absent: stand-in inpainter test skipped";
  const std::string dir = testing::MakeTempDir("inpaint-pass");
  const std::string script = dir + "/standin.py";
  {
    std::ofstream f(script);
    f << kStandIn;
  }
  std::string err;
  // Backward motion: every sample has fill pixels along the frame.
  ASSERT_EQ(testing::RunCliBinary("generate --pairs-per-image 4 --range tz:-0.3,-0.2 --out " + dir + "/a", &err), 0) << err;
  fs::copy(dir + "/a", dir + "/b", fs::copy_options::recursive);
  fs::copy(dir + "/a", dir + "/orig", fs::copy_options::recursive);
  const std::string cmd = "--exchange-format ppm --inpaint-command '/usr/bin/python3 " + script + " {image} {mask} {out}";
  ASSERT_EQ(testing::RunCliBinary("inpaint " + dir + "/a " + cmd + "'", &err), 0) << err;

  // Killed during its third sample (after the command wrote its result, before the rename).
  const int killed = testing::RunCliBinary("inpaint " + dir + "/b " + cmd + " " + dir + "/kill-3'", &err);
  EXPECT_NE(killed, 0) << "the stand-in was to kill the pass";
  std::ifstream rec(dir + "/b/inpaint-done.txt");
  int done_lines = 0;
  for (std::string l; std::getline(rec, l);) ++done_lines;
  EXPECT_EQ(done_lines, 2) << "two samples were finished before the kill";
  ASSERT_EQ(testing::RunCliBinary("inpaint " + dir + "/b " + cmd + "'", &err), 0) << err;
  EXPECT_NE(err.find("2 already done"), std::string::npos) << err;
  EXPECT_EQ(FilesUnder(dir + "/a"), FilesUnder(dir + "/b")) << "resumed pass differs from the uninterrupted one";

  // Only fill pixels changed, and they hold the stand-in's output (inverted zeroed input = white).
  const std::vector<nlohmann::json> lines = ReadManifestFile(dir + "/a/manifest.jsonl");
  ASSERT_EQ(lines.size(), 4u);
  for (const nlohmann::json& j : lines) {
    const std::string img2 = j["files"]["img2"], hole = j["files"]["hole"];
    const cv::Mat3b before = cv::imread(dir + "/orig/" + img2), after = cv::imread(dir + "/a/" + img2);
    const cv::Mat1b mask = cv::imread(dir + "/orig/" + hole, cv::IMREAD_GRAYSCALE);
    ASSERT_GT(cv::countNonZero(mask), 0);
    int changed_outside = 0, wrong_inside = 0;
    for (int y = 0; y < mask.rows; ++y)
      for (int x = 0; x < mask.cols; ++x) {
        if (mask(y, x)) wrong_inside += after(y, x) != cv::Vec3b(255, 255, 255);
        else changed_outside += after(y, x) != before(y, x);
      }
    EXPECT_EQ(changed_outside, 0) << img2;
    EXPECT_EQ(wrong_inside, 0) << img2;
  }
  // A finished pass has nothing left to do.
  ASSERT_EQ(testing::RunCliBinary("inpaint " + dir + "/a " + cmd + "'", &err), 0) << err;
  EXPECT_NE(err.find("0 refined, 4 already done"), std::string::npos) << err;
}

TEST(InpaintPass, BadInputFailsCleanly) {
  const std::string dir = testing::MakeTempDir("inpaint-bad");
  std::string err;
  EXPECT_EQ(testing::RunCliBinary("inpaint " + dir + " --inpaint-command 'true {image} {mask} {out}'", &err), 1);
  EXPECT_NE(err.find(dir + "/manifest.jsonl"), std::string::npos) << err;
  EXPECT_EQ(testing::RunCliBinary("inpaint " + dir + " --inpaint-command 'true'", &err), 1);
  EXPECT_NE(err.find("{image}"), std::string::npos) << err;
}

// A webdataset dataset is refined in place too: img2 and hole are read from the tar, the refined
// img2 members go back by one rewrite of each tar (every other member as it was), and they are the
// bytes the same samples get in the samples layout. A pass killed inside a tar leaves it as it was
// and resumes to the files of an uninterrupted pass.
TEST(InpaintPass, WebDatasetTarsAreRefinedInPlace) {
  if (!fs::exists("/usr/bin/python3")) GTEST_SKIP() << "/usr/bin/python3 is absent: stand-in inpainter test skipped";
  const std::string dir = testing::MakeTempDir("inpaint-wds");
  const std::string script = dir + "/standin.py";
  {
    std::ofstream f(script);
    f << kStandIn;
  }
  std::string err;
  const std::string gen = "generate --pairs-per-image 3 --range tz:-0.3,-0.2 -q --out " + dir;
  ASSERT_EQ(testing::RunCliBinary(gen + "/s", &err), 0) << err;
  ASSERT_EQ(testing::RunCliBinary(gen + "/a --layout webdataset", &err), 0) << err;
  fs::copy(dir + "/a", dir + "/b", fs::copy_options::recursive);
  const auto orig = FilesUnder(dir + "/a");
  const std::string cmd = "--exchange-format ppm --inpaint-command '/usr/bin/python3 " + script + " {image} {mask} {out}";
  ASSERT_EQ(testing::RunCliBinary("inpaint " + dir + "/s " + cmd + "'", &err), 0) << err;
  ASSERT_EQ(testing::RunCliBinary("inpaint " + dir + "/a " + cmd + "'", &err), 0) << err;
  EXPECT_NE(err.find("3 refined"), std::string::npos) << err;

  const std::vector<nlohmann::json> lines = ReadManifestFile(dir + "/a/manifest.jsonl");
  ASSERT_EQ(lines.size(), 3u);
  const std::string shard = lines[0]["shard"];
  std::map<std::string, std::vector<unsigned char>> before, after;
  for (auto& [name, data] : ReadTar(dir + "/b/" + shard)) before[name] = data;  // b: not refined yet
  for (auto& [name, data] : ReadTar(dir + "/a/" + shard)) after[name] = data;
  ASSERT_EQ(before.size(), after.size());
  std::map<std::string, std::string> samples_img2;  // id -> img2 in the samples layout
  for (const nlohmann::json& j : ReadManifestFile(dir + "/s/manifest.jsonl")) samples_img2[j["id"]] = j["files"]["img2"];
  std::set<std::string> img2s;
  for (const nlohmann::json& j : lines) {
    const std::string img2 = j["files"]["img2"];
    img2s.insert(img2);
    ASSERT_TRUE(samples_img2.count(j["id"])) << j["id"];
    EXPECT_EQ(after[img2], ReadFileBytes(dir + "/s/" + samples_img2[j["id"]])) << img2;
    EXPECT_NE(after[img2], before[img2]) << img2;
  }
  for (const auto& [name, data] : before)
    if (!img2s.count(name)) {
      EXPECT_EQ(after[name], data) << name << " changed";
    }

  // Killed during its third sample: the tar is untouched and nothing is recorded; the rerun
  // gives the uninterrupted pass's files.
  EXPECT_NE(testing::RunCliBinary("inpaint " + dir + "/b " + cmd + " " + dir + "/kill-3'", &err), 0);
  auto b = FilesUnder(dir + "/b");
  EXPECT_EQ(b[shard], orig.at(shard));
  EXPECT_TRUE(b["inpaint-done.txt"].empty());
  ASSERT_EQ(testing::RunCliBinary("inpaint " + dir + "/b " + cmd + "'", &err), 0) << err;
  EXPECT_EQ(FilesUnder(dir + "/a"), FilesUnder(dir + "/b")) << "resumed pass differs from the uninterrupted one";
  ASSERT_EQ(testing::RunCliBinary("inpaint " + dir + "/a " + cmd + "'", &err), 0) << err;
  EXPECT_NE(err.find("0 refined, 3 already done"), std::string::npos) << err;
}

// A manifest line that is not a record (dataset/manifest.h) is an error naming the manifest and
// line; nothing is changed.
TEST(InpaintPass, BadManifestLinesAreClearErrors) {
  const std::string dir = testing::MakeTempDir("inpaint-records");
  std::string err;
  fs::create_directories(dir + "/bad");
  {
    std::ofstream f(dir + "/bad/manifest.jsonl");
    f << "{\"id\": 7, \"files\": {}}\n";
  }
  EXPECT_EQ(testing::RunCliBinary("inpaint " + dir + "/bad --inpaint-command 'cp {image} {out}; true {mask}'", &err), 1);
  EXPECT_NE(err.find(dir + "/bad/manifest.jsonl: line 1"), std::string::npos) << err;
  EXPECT_NE(err.find("'id'"), std::string::npos) << err;
}

}  // namespace
}  // namespace fa
