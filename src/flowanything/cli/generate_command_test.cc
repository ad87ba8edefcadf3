// The CLI as users drive it: determinism, layouts and formats, manifest, and bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/scene/demo_scene.h"
#include "flowanything/testing/test_data.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

using testing::MakeTempDir;
using testing::RunCliBinary;

// A small RGB-D input: the demo scene at 160x120, depth as PFM in metres.
struct Input {
  std::string dir, image, depth;
};
Input MakeInput() {
  Input in;
  in.dir = MakeTempDir("cli-in");
  const DemoScene s = MakeDemoScene(160, 120);
  in.image = in.dir + "/scene.png";
  in.depth = in.dir + "/scene.pfm";
  WritePng(in.image, s.image);
  WritePfm(in.depth, s.depth);
  return in;
}

std::vector<std::string> ListFiles(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out.push_back(fs::relative(e.path(), dir).string());
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<nlohmann::json> Manifest(const std::string& out) {
  std::ifstream f(out + "/manifest.jsonl");
  std::vector<nlohmann::json> lines;
  std::string line;
  while (std::getline(f, line)) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

TEST(GenerateCli, SameSeedSameBytesOtherSeedOtherMotion) {
  const Input in = MakeInput();
  const std::string a = MakeTempDir("det-a"), b = MakeTempDir("det-b"), c = MakeTempDir("det-c");
  const std::string common = " --image " + in.image + " --depth " + in.depth +
                             " --depth-kind depth --pairs-per-image 2 --format both --save-depth -q --out ";
  ASSERT_EQ(RunCliBinary("generate --seed 7" + common + a), 0);
  ASSERT_EQ(RunCliBinary("generate --seed 7 --threads 1" + common + b), 0);
  ASSERT_EQ(RunCliBinary("generate --seed 8" + common + c), 0);
  const auto files = ListFiles(a);
  EXPECT_EQ(files, ListFiles(b));
  EXPECT_EQ(files.size(), 1u + 2 * 9);  // manifest + 2 samples x (img1 img2 flo png valid occ hole depth1 depth2)
  for (const auto& f : files) EXPECT_EQ(ReadFileBytes(a + "/" + f), ReadFileBytes(b + "/" + f)) << f;
  EXPECT_NE(Manifest(a)[0]["t"], Manifest(c)[0]["t"]);
  EXPECT_NE(Manifest(a)[0]["t"], Manifest(a)[1]["t"]) << "pairs of one image get different motions";
}

TEST(GenerateCli, ManifestRecordsExactMotionAndFiles) {
  const Input in = MakeInput();
  const std::string out = MakeTempDir("manifest");
  ASSERT_EQ(RunCliBinary("generate --image " + in.image + " --depth " + in.depth +
                         " --depth-kind depth --motion 0.1,-0.05,0.2,0,0.01,0 --intrinsics 150,150,80,60 -q --out " + out),
            0);
  const auto m = Manifest(out);
  ASSERT_EQ(m.size(), 1u);
  const auto& j = m[0];
  for (const char* key : {"id", "source", "seed", "intrinsics", "R", "t", "planes", "files", "stats"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["t"], nlohmann::json({0.1, -0.05, 0.2}));
  EXPECT_DOUBLE_EQ(j["R"][2].get<double>(), std::sin(0.01));  // R = Rz Ry Rx: R[0][2] = sin(ay)
  EXPECT_EQ(j["intrinsics"]["fx"], 150.0);
  EXPECT_EQ(j["planes"], 64);
  for (const char* role : {"img1", "img2", "flow", "valid", "occ"}) {
    ASSERT_TRUE(j["files"].contains(role)) << role;
    EXPECT_TRUE(fs::exists(out + "/" + j["files"][role].get<std::string>())) << role;
  }
  // img1 is the source pixels unchanged.
  EXPECT_EQ(cv::norm(cv::imread(out + "/" + j["files"]["img1"].get<std::string>()), cv::imread(in.image), cv::NORM_INF), 0);
  // The stats agree with the written flow.
  const cv::Mat2f flow = ReadFlo(out + "/" + j["files"]["flow"].get<std::string>());
  double sum = 0;
  for (const auto& f : flow) sum += std::hypot(f[0], f[1]);
  EXPECT_NEAR(j["stats"]["flow_mean"].get<double>(), sum / flow.total(), 1e-3);
}

TEST(GenerateCli, FlatLayoutAsMpiFlowReadsIt) {
  const Input in = MakeInput();
  const std::string out = MakeTempDir("flat");
  ASSERT_EQ(RunCliBinary("generate --image " + in.image + " --depth " + in.depth + " --layout flat --format kitti -q --out " + out), 0);
  EXPECT_TRUE(fs::exists(out + "/image_1/scene_000.png"));
  EXPECT_TRUE(fs::exists(out + "/image_2/scene_000.png"));
  EXPECT_TRUE(fs::exists(out + "/flow/scene_000.png"));
  EXPECT_TRUE(fs::exists(out + "/occ/scene_000.png"));
  cv::Mat2f f;
  cv::Mat1b v;
  ReadKittiFlow(out + "/flow/scene_000.png", &f, &v);
  EXPECT_EQ(f.size(), cv::Size(160, 120));
}

TEST(GenerateCli, FolderInputMatchedByStem) {
  const Input in = MakeInput();
  const std::string images = MakeTempDir("imgs"), depths = MakeTempDir("deps"), out = MakeTempDir("folder");
  for (const char* stem : {"b", "a"}) {
    fs::copy_file(in.image, images + "/" + stem + ".png");
    fs::copy_file(in.depth, depths + "/" + stem + ".pfm");
  }
  ASSERT_EQ(RunCliBinary("generate --images " + images + " --depths " + depths + " --depth-kind depth -q --out " + out), 0);
  const auto m = Manifest(out);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0]["id"], "a_000");
  EXPECT_EQ(m[1]["id"], "b_000");
}

TEST(GenerateCli, DefaultRunUsesTheBuiltInScene) {
  const std::string out = MakeTempDir("default");
  std::string err;
  ASSERT_EQ(RunCliBinary("generate --out " + out, &err), 0) << err;
  EXPECT_NE(err.find("built-in"), std::string::npos);
  EXPECT_TRUE(fs::exists(out + "/demo_000/flow.flo"));
}

// Bad input: non-zero exit, one line naming the file, and no sample on disk.
struct BadCase {
  std::string name, args, must_name;
};

TEST(GenerateCli, BadInputFailsCleanlyNamingTheFile) {
  const Input in = MakeInput();
  const std::string d = in.dir;
  WriteFileBytes(d + "/text.png", std::string("not an image\n").data(), 13);
  const auto png = ReadFileBytes(in.image);
  WriteFileBytes(d + "/trunc.png", png.data(), png.size() / 2);
  WritePfm(d + "/small.pfm", cv::Mat1f(40, 30, 2.f));
  WritePfm(d + "/zeros.pfm", cv::Mat1f(120, 160, 0.f));
  cv::Mat1f nan(120, 160, std::numeric_limits<float>::quiet_NaN());
  WritePfm(d + "/nan.pfm", nan);
  WriteFileBytes(d + "/blocker", "x", 1);
  const std::string ok_in = " --image " + in.image + " --depth " + in.depth;
  const std::vector<BadCase> cases = {
      {"missing image", " --image " + d + "/nope.png --depth " + in.depth, "nope.png"},
      {"missing depth", " --image " + in.image + " --depth " + d + "/nope.pfm", "nope.pfm"},
      {"text as png", " --image " + d + "/text.png --depth " + in.depth, "text.png"},
      {"truncated png", " --image " + d + "/trunc.png --depth " + in.depth, "trunc.png"},
      {"size mismatch", " --image " + in.image + " --depth " + d + "/small.pfm", "small.pfm"},
      {"all-zero depth", " --image " + in.image + " --depth " + d + "/zeros.pfm", "zeros.pfm"},
      {"all-NaN depth", " --image " + in.image + " --depth " + d + "/nan.pfm", "nan.pfm"},
      {"bad motion", ok_in + " --motion 1,2,3", "--motion"},
  };
  for (const BadCase& c : cases) {
    const std::string out = MakeTempDir("bad");
    std::string err;
    const int rc = RunCliBinary("generate" + c.args + " --out " + out + "/o", &err);
    EXPECT_NE(rc, 0) << c.name;
    EXPECT_NE(err.find(c.must_name), std::string::npos) << c.name << ": " << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << c.name << ": " << err;
    EXPECT_FALSE(fs::exists(out + "/o")) << c.name << ": nothing may be written";
  }
  // An output folder that cannot be created.
  std::string err;
  EXPECT_NE(RunCliBinary("generate" + ok_in + " --out " + d + "/blocker/out", &err), 0);
  EXPECT_NE(err.find("blocker/out"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
}

// A bad value of a closed-set flag, a range or an object motion: exit 1, one line naming the flag
// and the value (the library's message, the field spelled as the flag), nothing written.
TEST(GenerateCli, BadEnumRangeAndObjectMotionNameTheFlagAndTheValue) {
  const std::string d = MakeTempDir("bad-values");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--depth-kind foo", "--depth-kind: unknown kind 'foo' (depth, disparity, inverse)"},
      {"--depth-kind 2", "--depth-kind: unknown kind '2'"},
      {"--object-order biggest", "--object-order: unknown order 'biggest' (largest, random)"},
      {"--format png", "--format: unknown format 'png' (flo, kitti, both)"},
      {"--layout tree", "--layout: unknown layout 'tree' (samples, flat, webdataset)"},
      {"--missing-depth drop", "--missing-depth: unknown value 'drop' (complete, fill, farthest)"},
      {"--preset city", "--preset: unknown preset 'city' (driving, general)"},
      {"--range tx", "--range: expected NAME:LO,HI, got 'tx'"},
      {"--range tx:1,0", "--range: LO and HI must be finite with LO <= HI, got 'tx:1,0'"},
      {"--range tq:0,1", "--range: unknown component 'tq'"},
      {"--range tx:a,1", "--range: 'a' is not a number"},
      {"--objects 1 --object-motion x:0,0,0,0,0,0", "--object-motion: expected K:tx,ty,tz,ax,ay,az (K from 1), got 'x:0,0,0,0,0,0'"},
      {"--objects 1 --object-motion 1:0,0", "--object-motion: need 6 numbers"},
      {"--intrinsics 1,2,3", "--intrinsics: need fx,fy,cx,cy, all finite, with fx, fy > 0; got '1,2,3'"},
  };
  for (const auto& [flags, message] : cases) {
    std::string err;
    EXPECT_EQ(RunCliBinary("generate -q " + flags + " --out " + d + "/o", &err), 1) << flags << ": " << err;
    EXPECT_NE(err.find("flowanything: error: " + message), std::string::npos) << flags << ": " << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << flags << ": " << err;
    EXPECT_FALSE(fs::exists(d + "/o")) << flags;
  }
  std::string err;  // bench binds the same enum
  EXPECT_EQ(RunCliBinary("bench --preset city --sizes 64x48 --threads 1 --repeat 1", &err), 1) << err;
  EXPECT_NE(err.find("--preset: unknown preset 'city'"), std::string::npos) << err;
}

}  // namespace
}  // namespace fa
