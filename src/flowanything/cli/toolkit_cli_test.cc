// `eval`, `viz` and `inspect` as users run them, on files written here and on a dataset made by
// `flowanything generate`; the HTML report is opened in headless Chromium.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowanything/viz/colour_wheel.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/image_io.h"
#include "flowanything/testing/test_data.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

using testing::MakeTempDir;
using testing::RunCliBinary;

std::string ReadText(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

nlohmann::json ReadJson(const std::string& path) { return nlohmann::json::parse(ReadText(path)); }

// One small dataset for all tests here: the built-in scene, three pairs (about a second).
const std::string& GeneratedDataset() {
  static const std::string dir = [] {
    const std::string d = MakeTempDir("toolkit-ds") + "/ds";
    std::string err;
    if (RunCliBinary("generate --out " + d + " --pairs-per-image 3 -q", &err) != 0) ADD_FAILURE() << err;
    return d;
  }();
  return dir;
}

// "flowanything: error: ..." on exactly one line that names `path`.
void ExpectOneLineErrorNaming(const std::string& err, const std::string& path) {
  EXPECT_NE(err.find("error"), std::string::npos) << err;
  EXPECT_NE(err.find(path), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
}

TEST(EvalCli, FilesToJsonAndBadInput) {
  const std::string d = MakeTempDir("eval-cli");
  cv::Mat2f gt(3, 4, cv::Vec2f(2, 0)), pred(3, 4, cv::Vec2f(2, 0));
  pred(0, 0) = {2, 4};  // one pixel off by 4: EPE 4 / 12, Fl 1 / 12 (4 > 3 and > 5 % of 2)
  WriteFlowFile(d + "/gt.png", gt);
  WriteFlowFile(d + "/pred.npy", pred);
  std::string err;
  ASSERT_EQ(RunCliBinary("eval --pred " + d + "/pred.npy --gt " + d + "/gt.png --json-out " + d + "/r.json", &err), 0) << err;
  const nlohmann::json j = ReadJson(d + "/r.json");
  EXPECT_DOUBLE_EQ(j["epe"]["pooled"].get<double>(), 4.0 / 12);
  EXPECT_DOUBLE_EQ(j["epe"]["per_image"].get<double>(), 4.0 / 12);
  EXPECT_DOUBLE_EQ(j["fl_all"]["pooled"].get<double>(), 100.0 / 12);
  EXPECT_DOUBLE_EQ(j["px3"]["pooled"].get<double>(), 100.0 / 12);
  EXPECT_DOUBLE_EQ(j["px5"]["per_image"].get<double>(), 0.0);
  EXPECT_EQ(j["pixels"].get<long>(), 12);

  WriteFlowFile(d + "/small.flo", cv::Mat2f(3, 3, cv::Vec2f(0, 0)));
  EXPECT_EQ(RunCliBinary("eval --pred " + d + "/small.flo --gt " + d + "/gt.png", &err), 1);
  ExpectOneLineErrorNaming(err, d + "/small.flo");
  auto bytes = ReadFileBytes(d + "/small.flo");
  WriteFileBytes(d + "/trunc.flo", bytes.data(), 20);
  EXPECT_EQ(RunCliBinary("eval --pred " + d + "/trunc.flo --gt " + d + "/gt.png", &err), 1);
  ExpectOneLineErrorNaming(err, d + "/trunc.flo");
  bytes[0] = 'X';
  WriteFileBytes(d + "/tag.flo", bytes);
  EXPECT_EQ(RunCliBinary("eval --pred " + d + "/tag.flo --gt " + d + "/gt.png", &err), 1);
  ExpectOneLineErrorNaming(err, d + "/tag.flo");
}

TEST(EvalCli, RealTruthAgainstItselfIsZero) {
  FA_REQUIRE_SHARED_DATA(data);
  const std::string d = MakeTempDir("eval-real");
  const std::string gt = data + "/flow_gt/middlebury_rubberwhale/flow_gt_oftk.flo";
  std::string err;
  ASSERT_EQ(RunCliBinary("eval --pred " + gt + " --gt " + gt + " --json-out " + d + "/r.json", &err), 0) << err;
  const nlohmann::json j = ReadJson(d + "/r.json");
  for (const char* k : {"epe", "fl_all", "px1", "px3", "px5"}) {
    EXPECT_EQ(j[k]["pooled"].get<double>(), 0.0) << k;
    EXPECT_EQ(j[k]["per_image"].get<double>(), 0.0) << k;
  }
  EXPECT_GT(j["pixels"].get<long>(), 100000);
  EXPECT_LT(j["pixels"].get<long>(), 584 * 388) << "unknown pixels (1e10) are not evaluated";
}

TEST(VizCli, ColourErrorMapAndSampleSheet) {
  const std::string d = MakeTempDir("viz-cli");
  cv::Mat2f f(20, 30, cv::Vec2f(3, 0));
  f(5, 5) = {-3, 0};
  cv::Mat1b valid(f.size(), uchar(1));
  valid(0, 0) = 0;
  WriteFlowFile(d + "/f.flo", f, valid);
  std::string err;
  ASSERT_EQ(RunCliBinary("viz " + d + "/f.flo --out " + d + "/c.png", &err), 0) << err;
  const cv::Mat3b c = cv::imread(d + "/c.png");
  ASSERT_EQ(c.size(), f.size());
  EXPECT_EQ(c(1, 1), cv::Vec3b(0, 0, 255));      // right at the max radius: red (BGR)
  EXPECT_EQ(c(5, 5), cv::Vec3b(255, 209, 0));    // left: (0, 209, 255) RGB
  EXPECT_EQ(c(0, 0), cv::Vec3b(0, 0, 0));        // unknown
  ASSERT_EQ(RunCliBinary("viz " + d + "/f.flo --max-flow 6 --out " + d + "/c6.png", &err), 0) << err;
  EXPECT_EQ(cv::imread(d + "/c6.png").at<cv::Vec3b>(1, 1), cv::Vec3b(127, 127, 255));  // radius 0.5

  WriteFlowFile(d + "/g.flo", cv::Mat2f(20, 30, cv::Vec2f(3, 0)));
  ASSERT_EQ(RunCliBinary("viz --pred " + d + "/f.flo --gt " + d + "/g.flo --out " + d + "/e.png", &err), 0) << err;
  const cv::Mat3b e = cv::imread(d + "/e.png");
  EXPECT_EQ(e(1, 1), cv::Vec3b(149, 54, 49));    // exact: the devkit's first colour
  EXPECT_EQ(e(5, 5), cv::Vec3b(97, 174, 253));   // epe 6 on |F| 3: n = min(6 / 3, 20 * 6 / 3) = 2 -> [2, 4)
  EXPECT_EQ(e(0, 0), cv::Vec3b(0, 0, 0));

  const std::string ds = GeneratedDataset();
  ASSERT_EQ(RunCliBinary("viz --dataset " + ds + " --id demo_001 --out " + d + "/sheet.png", &err), 0) << err;
  const cv::Mat3b sheet = cv::imread(d + "/sheet.png");
  const cv::Mat3b img1 = cv::imread(ds + "/demo_001/img1.png");
  ASSERT_EQ(sheet.size(), cv::Size(3 * img1.cols, 2 * img1.rows));
  EXPECT_EQ(sheet(img1.rows / 2, img1.cols / 2), img1(img1.rows / 2, img1.cols / 2));
  ASSERT_EQ(RunCliBinary("viz --sample " + ds + "/demo_001 --out " + d + "/sheet2.png", &err), 0) << err;
  EXPECT_EQ(ReadFileBytes(d + "/sheet.png"), ReadFileBytes(d + "/sheet2.png"));

  EXPECT_EQ(RunCliBinary("viz --out " + d + "/x.png", &err), 1);
  EXPECT_EQ(RunCliBinary("viz --dataset " + ds + " --id nope --out " + d + "/x.png", &err), 1);
  ExpectOneLineErrorNaming(err, "manifest.jsonl");
}

TEST(InspectCli, ReportNumbersMatchTheFiles) {
  const std::string ds = GeneratedDataset();
  const std::string d = MakeTempDir("inspect-cli");
  std::string err;
  ASSERT_EQ(RunCliBinary("inspect " + ds + " --html " + d + "/r.html --json " + d + "/r.json", &err), 0) << err;
  const nlohmann::json j = ReadJson(d + "/r.json");
  EXPECT_EQ(j["samples"].get<int>(), 3);
  EXPECT_EQ(j["source_images"].get<int>(), 1);
  EXPECT_EQ(j["manifest_stats_mismatches"].get<int>(), 0);
  ASSERT_EQ(j["per_sample"].size(), 3u);
  long hist = 0;
  for (const auto& c : j["flow_magnitude_histogram"]["counts"]) hist += c.get<long>();
  EXPECT_EQ(hist, j["valid_pixels"].get<long>());
  double prev = -1;
  for (const auto& id : j["worst"]) {
    for (const auto& s : j["per_sample"])
      if (s["id"] == id) {
        EXPECT_GE(s["psnr"].get<double>(), prev) << "worst first";
        prev = s["psnr"].get<double>();
        // Generated labels explain their frames: agreement far above a wrong flow's ~15 dB.
        EXPECT_GT(s["psnr"].get<double>(), 25.0);
      }
  }
  EXPECT_EQ(j["worst"].size(), 3u);
  EXPECT_EQ(j["settings"]["size"]["640x480"].get<int>(), 3);
  EXPECT_EQ(j["settings"]["layout"]["samples"].get<int>(), 3);
  // Occluded fractions: the manifest's own numbers, recomputed from occ.png / valid.png.
  std::ifstream m(ds + "/manifest.jsonl");
  std::string line;
  std::getline(m, line);
  const nlohmann::json first = nlohmann::json::parse(line);
  EXPECT_NEAR(j["per_sample"][0]["occluded_fraction"].get<double>(), first["stats"]["occluded_fraction"].get<double>(), 1e-9);
  const std::string html = ReadText(d + "/r.html");
  EXPECT_EQ(html.find("src=\"http"), std::string::npos) << "self-contained";
  size_t imgs = 0;
  for (size_t p = html.find("<img "); p != std::string::npos; p = html.find("<img ", p + 1)) ++imgs;
  EXPECT_EQ(imgs, 15u) << "5 thumbnails for each of the 3 worst samples";
}

TEST(InspectCli, BrokenDatasetsAreOneLineErrors) {
  const std::string d = MakeTempDir("inspect-bad");
  std::string err;
  EXPECT_EQ(RunCliBinary("inspect " + d, &err), 1);
  ExpectOneLineErrorNaming(err, d + "/manifest.jsonl");
  const std::string ds = d + "/copy";
  fs::copy(GeneratedDataset(), ds, fs::copy_options::recursive);
  fs::remove(ds + "/demo_002/occ.png");
  EXPECT_EQ(RunCliBinary("inspect " + ds, &err), 1);
  ExpectOneLineErrorNaming(err, ds + "/demo_002/occ.png");
  {
    std::ofstream m(ds + "/manifest.jsonl", std::ios::app);
    m << "{not json\n";
  }
  EXPECT_EQ(RunCliBinary("inspect " + ds, &err), 1);
  ExpectOneLineErrorNaming(err, "line 4");
}

// Runs Chromium headless on `url`; returns its exit status.
int Chromium(const std::string& args, const std::string& url, const std::string& stdout_file) {
  const std::string profile = MakeTempDir("chromium-profile");
  const std::string cmd = "timeout 120 /usr/bin/chromium --headless --no-sandbox --disable-gpu --disable-quic "
                          "--no-first-run --disable-background-networking --disable-component-update --disable-sync "
                          "--user-data-dir=" + profile + " " + args + " '" + url + "' > " + stdout_file + " 2> /dev/null";
  const int status = std::system(cmd.c_str());
  std::error_code ec;
  fs::remove_all(profile, ec);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(InspectCli, ReportOpensInHeadlessChromiumWithEveryImage) {
  if (!fs::exists("/usr/bin/chromium")) GTEST_SKIP() << "/usr/bin/chromium is absent (tools/setup.sh installs it): skipped";
  const std::string ds = GeneratedDataset();
  const std::string d = MakeTempDir("inspect-chromium");
  std::string err;
  ASSERT_EQ(RunCliBinary("inspect " + ds + " --html " + d + "/report.html --json " + d + "/report.json", &err), 0) << err;
  const std::string url = "file://" + fs::canonical(d + "/report.html").string();
  // The report's own check runs on load: every <img> complete with a decoded size.
  ASSERT_EQ(Chromium("--dump-dom", url, d + "/dom.html"), 0);
  const std::string dom = ReadText(d + "/dom.html");
  EXPECT_NE(dom.find("data-images-loaded=\"15/15\""), std::string::npos) << dom.substr(0, 300);
  EXPECT_NE(dom.find("15 of 15 images loaded"), std::string::npos);

  ASSERT_EQ(Chromium("--screenshot=" + d + "/shot.png --window-size=1200,900", url, d + "/shot.txt"), 0);
  const cv::Mat3b shot = cv::imread(d + "/shot.png");
  ASSERT_EQ(shot.size(), cv::Size(1200, 900));
  cv::Scalar mean, sd;
  cv::meanStdDev(shot, mean, sd);
  EXPECT_GT(sd[0] + sd[1] + sd[2], 30) << "screenshot is blank";
  // Dark text and the charts' blue bars (#3b75af) are on the first screen.
  cv::Mat grey;
  cv::cvtColor(shot, grey, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(grey < 90), 1200 * 900 / 500) << "no text rendered";
  cv::Mat1b bars;
  cv::inRange(shot, cv::Scalar(0xaf - 12, 0x75 - 12, 0x3b - 12), cv::Scalar(0xaf + 12, 0x75 + 12, 0x3b + 12), bars);
  EXPECT_GT(cv::countNonZero(bars), 1200 * 900 / 200) << "no chart rendered";
}

TEST(PlotCli, WritesTheCurvesAndBadRunsAreOneLineErrors) {
  const std::string d = MakeTempDir("plot-cli");
  std::string log;
  for (int s = 1; s <= 40; ++s)
    log += "{\"kind\":\"train\",\"step\":" + std::to_string(s) + ",\"loss\":" + std::to_string(10.0 / s) +
           ",\"epe\":" + std::to_string(20.0 / s) + ",\"lr\":0.0001}\n";
  log += "{\"kind\":\"val\",\"step\":40,\"set\":\"sintel:/data/Sintel\",\"epe\":2.5,\"pairs\":8}\n";
  log += "{\"kind\":\"train\",\"step\":41,\"lo";  // cut short by a kill
  WriteFileBytes(d + "/log.jsonl", log.data(), log.size());
  std::string err;
  ASSERT_EQ(RunCliBinary("plot " + d + " --smooth 4 --out-png " + d + "/c.png --out-html " + d + "/c.html", &err), 0) << err;
  const cv::Mat3b png = cv::imread(d + "/c.png");
  EXPECT_EQ(png.size(), cv::Size(3 * 560, 36 + 2 * 340));
  const std::string html = ReadText(d + "/c.html");
  EXPECT_NE(html.find("data-series=\"train, mean of 4\""), std::string::npos);
  EXPECT_NE(html.find("<td>sintel:/data/Sintel</td><td>40</td><td>2.500</td>"), std::string::npos);
  EXPECT_FALSE(fs::exists(d + "/curves.png"));
  ASSERT_EQ(RunCliBinary("plot " + d, &err), 0) << err;
  EXPECT_TRUE(fs::exists(d + "/curves.png"));
  EXPECT_TRUE(fs::exists(d + "/curves.html"));
  EXPECT_EQ(RunCliBinary("plot --help", &err), 0);

  const std::string bad = MakeTempDir("plot-cli-bad");
  EXPECT_EQ(RunCliBinary("plot " + bad + "/nope", &err), 1);
  ExpectOneLineErrorNaming(err, bad + "/nope");
  EXPECT_EQ(RunCliBinary("plot " + bad, &err), 1);
  ExpectOneLineErrorNaming(err, bad + "/log.jsonl");
  WriteFileBytes(bad + "/log.jsonl", "", 0);
  EXPECT_EQ(RunCliBinary("plot " + bad, &err), 1);
  ExpectOneLineErrorNaming(err, bad + "/log.jsonl");
  EXPECT_NE(err.find("empty"), std::string::npos) << err;
  const std::string val_only = "{\"kind\":\"val\",\"step\":1,\"set\":\"a\",\"epe\":3}\n";
  WriteFileBytes(bad + "/log.jsonl", val_only.data(), val_only.size());
  EXPECT_EQ(RunCliBinary("plot " + bad, &err), 1);
  ExpectOneLineErrorNaming(err, bad + "/log.jsonl");
  EXPECT_NE(err.find("no train lines"), std::string::npos) << err;
  EXPECT_EQ(RunCliBinary("plot " + d + " --smooth -1", &err), 1);
  EXPECT_NE(err.find("--smooth"), std::string::npos) << err;
  EXPECT_EQ(RunCliBinary("plot " + d + " --out-html " + bad + "/no/dir/c.html --out-png " + bad + "/c.png", &err), 1);
  ExpectOneLineErrorNaming(err, bad + "/no/dir/c.html");
  for (const auto& e : fs::directory_iterator(bad)) EXPECT_EQ(e.path().filename(), "log.jsonl") << "nothing half-written";
}

}  // namespace
}  // namespace fa

namespace fa {
namespace {

// Only train chooses the passive OpenMP wait for itself (util/openmp_wait.h); bench, like flow and
// eval, keeps libgomp's spin and shares the cores (nets/thread_share.h): bench --model reports the
// wait and the thread rule its process runs under.
std::string BenchHeader(const std::string& env) {
  const std::string out = MakeTempDir("wait-policy") + "/out.txt";
  const std::string cmd = env + " " + FA_CLI_PATH +
                          " bench --model dis-ultrafast --model-sizes 64x48 --threads 1 --repeat 1 > " + out + " 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  return ReadText(out);
}

TEST(WaitPolicy, InferenceSpinsAndSharesTheCoresUnlessTheUserChose) {
  const std::string plain = BenchHeader("env -u OMP_WAIT_POLICY -u GOMP_SPINCOUNT -u FLOWANYTHING_FIXED_THREADS");
  EXPECT_NE(plain.find("OMP_WAIT_POLICY=unset; threads at most as asked, the cores other processes leave"),
            std::string::npos) << plain;
  EXPECT_NE(BenchHeader("env OMP_WAIT_POLICY=ACTIVE").find("OMP_WAIT_POLICY=ACTIVE"), std::string::npos);
  EXPECT_NE(BenchHeader("env -u OMP_WAIT_POLICY FLOWANYTHING_FIXED_THREADS=1").find("threads as asked"), std::string::npos);
}

TEST(WaitPolicy, ContentionBenchRejectsUnknownJobs) {
  std::string err;
  EXPECT_EQ(RunCliBinary("bench --contention render", &err), 1);
  EXPECT_NE(err.find("unknown job 'render'"), std::string::npos) << err;
  for (const char* bad : {"SPIN=", "SPIN=12x", "LAZY"}) {
    EXPECT_EQ(RunCliBinary(std::string("bench --contention flow --wait-policies ") + bad, &err), 1) << bad;
    EXPECT_NE(err.find("unknown wait policy"), std::string::npos) << err;
  }
}

}  // namespace
}  // namespace fa
