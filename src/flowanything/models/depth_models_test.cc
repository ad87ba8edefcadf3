// Real models on real data, the weight-free prior on every shared photo, and the CLI: model flags,
// a complete sample from a depth model, and bad models failing at start-up before anything is written.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <numeric>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/models/inference_engine.h"
#include "flowanything/models/network_models.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

const char* kTcModel = "/models/tcmonodepth_tcsmallnet_192x320.onnx";

std::vector<double> Ranks(const std::vector<double>& v) {
  std::vector<size_t> idx(v.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return v[a] < v[b]; });
  std::vector<double> r(v.size());
  for (size_t i = 0; i < idx.size();) {
    size_t j = i;
    while (j + 1 < idx.size() && v[idx[j + 1]] == v[idx[i]]) ++j;
    const double mean_rank = 0.5 * (i + j);  // ties share their mean rank
    for (size_t k = i; k <= j; ++k) r[idx[k]] = mean_rank;
    i = j + 1;
  }
  return r;
}

double Spearman(const std::vector<double>& a, const std::vector<double>& b) {
  const std::vector<double> ra = Ranks(a), rb = Ranks(b);
  const double n = static_cast<double>(a.size());
  const double ma = std::accumulate(ra.begin(), ra.end(), 0.0) / n, mb = std::accumulate(rb.begin(), rb.end(), 0.0) / n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < ra.size(); ++i) {
    sab += (ra[i] - ma) * (rb[i] - mb);
    saa += (ra[i] - ma) * (ra[i] - ma);
    sbb += (rb[i] - mb) * (rb[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

TEST(Spearman, KnownValues) {
  EXPECT_NEAR(Spearman({1, 2, 3, 4}, {10, 20, 30, 40}), 1.0, 1e-12);
  EXPECT_NEAR(Spearman({1, 2, 3, 4}, {4, 3, 2, 1}), -1.0, 1e-12);
  EXPECT_NEAR(Spearman({1, 2, 3, 4, 5}, {2, 1, 4, 3, 5}), 0.8, 1e-12);  // 1 - 6*4/(5*24)
}

// The real TCMonoDepth CNN (OpenCV dnn) on the real Middlebury motorcycle: the disparity our tool
// builds its MPI on ranks like the true disparity.
TEST(OnnxDepth, TcMonoDepthOnTheMotorcycleRanksLikeTheTrueDisparity) {
  FA_REQUIRE_SHARED_DATA(data);
  const std::string dir = data + "/stereo/middlebury_motorcycle";
  const cv::Mat3b image = ReadPhoto(dir + "/motorcycle_left.png");
  const cv::Mat gt = ReadPfm(dir + "/disp_left.pfm");
  ASSERT_EQ(gt.size(), image.size());
  const NetworkDepth model(std::shared_ptr<const InferenceEngine>(LoadEngine(data + kTcModel, 2)),
                           FindDepthPreset("tcmonodepth"));
  const SceneDepth depth = model.Estimate(image, "motorcycle_left.png");
  ASSERT_EQ(depth.disparity.size(), image.size());
  std::vector<double> ours, truth;
  for (int y = 0; y < gt.rows; ++y)
    for (int x = 0; x < gt.cols; ++x) {
      const float g = gt.at<float>(y, x);
      if (!std::isfinite(g) || g <= 0) continue;  // inf = unknown
      ours.push_back(depth.disparity(y, x));
      truth.push_back(g);
    }
  ASSERT_GT(ours.size(), gt.total() / 2);
  const double rho = Spearman(ours, truth);
  std::cout << "[ figure ] tcmonodepth on motorcycle_left: Spearman " << rho << " over " << ours.size() << " pixels\n";
  EXPECT_GE(rho, 0.7);
}

// The weight-free prior on every shared photo: grey, RGB, JPEG, PNG.
TEST(GeometricPrior, EveryPhotoGetsAPlausibleDepthOrdering) {
  FA_REQUIRE_SHARED_DATA(data);
  int photos = 0;
  for (const auto& entry : fs::directory_iterator(data + "/photos")) {
    const std::string path = entry.path().string();
    const std::string ext = entry.path().extension().string();
    if (ext != ".png" && ext != ".jpg") continue;
    ++photos;
    const cv::Mat3b image = ReadPhoto(path);
    const SceneDepth d = GeometricDepthPrior().Estimate(image, path);
    ASSERT_EQ(d.disparity.size(), image.size()) << path;
    double lo, hi;
    cv::minMaxLoc(d.disparity, &lo, &hi);
    EXPECT_GT(lo, 0) << path;
    EXPECT_TRUE(std::isfinite(hi)) << path;
    EXPECT_GT(hi / lo, 5) << path << ": depth has no range";
    const int third = image.rows / 3;
    const double top = cv::mean(d.disparity.rowRange(0, third))[0];
    const double bottom = cv::mean(d.disparity.rowRange(image.rows - third, image.rows))[0];
    EXPECT_GT(bottom, 1.5 * top) << path << ": lower rows should be nearer on average";
  }
  EXPECT_GE(photos, 8);
}

// An upright object standing on a textured floor gets one depth, stepping at its outline.
TEST(GeometricPrior, DepthStepsFollowObjectBoundaries) {
  cv::Mat3b image(120, 160, cv::Vec3b(90, 90, 90));
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 160; ++x)
      if ((x / 4 + y / 4) % 2) image(y, x) = cv::Vec3b(100, 100, 100);  // faint floor texture
  const cv::Rect box(60, 30, 30, 60);                                     // rows 30..89
  image(box).setTo(cv::Vec3b(20, 40, 230));
  const cv::Mat1f p = GeometricDepthPrior::InverseDepth(image);
  // Inside the box: nearly constant (the ground's disparity at its bottom row), while the ground
  // plane itself changes a lot over the same rows.
  const cv::Mat1f inner = p(cv::Rect(65, 35, 20, 50));
  double in_lo, in_hi;
  cv::minMaxLoc(inner, &in_lo, &in_hi);
  const double ground_change = p(84, 20) - p(35, 20);
  EXPECT_GT(ground_change, 0.2);
  EXPECT_LT(in_hi - in_lo, 0.25 * ground_change);
  // At the top of the box the depth steps: the box is nearer than the floor just beside it.
  EXPECT_GT(p(40, 75) - p(40, 50), 0.5 * ground_change);
}

bool HasSample(const std::string& dir) {
  if (!fs::is_directory(dir)) return false;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().filename() == "flow.flo" || e.path().extension() == ".flo") return true;
  return false;
}

TEST(ModelCli, ADepthModelRunWritesACompleteSample) {
  FA_REQUIRE_SHARED_DATA(data);
  const std::string out = testing::MakeTempDir("cli-depth-model") + "/out";
  std::string err;
  const int rc = testing::RunCliBinary("generate --image " + data + "/stereo/middlebury_motorcycle/motorcycle_left.png "
                                       "--depth-model " + data + kTcModel + " --depth-model-kind tcmonodepth --save-depth "
                                       "--model-threads 2 -q --out " + out, &err);
  ASSERT_EQ(rc, 0) << err;
  const std::string s = out + "/motorcycle_left_000";
  for (const char* f : {"img1.png", "img2.png", "flow.flo", "valid.png", "occ.png", "hole.png", "depth1.pfm", "depth2.pfm"})
    EXPECT_TRUE(fs::exists(s + "/" + f)) << f;
  std::ifstream manifest(out + "/manifest.jsonl");
  std::string line;
  ASSERT_TRUE(std::getline(manifest, line));
  EXPECT_NE(line.find("model:tcmonodepth"), std::string::npos) << line;
  // --save-depth writes the depth actually used: the model's, not the prior's.
  const cv::Mat saved = ReadPfm(s + "/depth1.pfm");
  const cv::Mat3b image = ReadPhoto(data + "/stereo/middlebury_motorcycle/motorcycle_left.png");
  const NetworkDepth model(std::shared_ptr<const InferenceEngine>(LoadEngine(data + kTcModel, 1)),
                           FindDepthPreset("tcmonodepth"));
  const SceneDepth d = model.Estimate(image, "m");
  EXPECT_NEAR(saved.at<float>(250, 370), 1.f / d.disparity(250, 370), 1e-3 / d.disparity(250, 370));
}

TEST(ModelCli, APositionalPhotoWithoutDepthUsesThePriorAndSaysSoOnce) {
  FA_REQUIRE_SHARED_DATA(data);
  const std::string out = testing::MakeTempDir("cli-prior") + "/out";
  std::string err;
  ASSERT_EQ(testing::RunCliBinary("generate " + data + "/photos/camera.png --out " + out, &err), 0) << err;
  EXPECT_TRUE(fs::exists(out + "/camera_000/flow.flo"));
  size_t count = 0;
  for (size_t at = err.find("depth model"); at != std::string::npos; at = err.find("depth model", at + 1)) ++count;
  EXPECT_EQ(count, 1u) << err;
  EXPECT_NE(err.find("geometric depth prior"), std::string::npos) << err;
}

// Bad models fail at start-up: non-zero exit, one stderr line naming the model, no sample written.
void ExpectStartUpError(const std::string& flags, const std::string& model) {
  const std::string out = testing::MakeTempDir("cli-bad-model") + "/out";
  std::string err;
  const int rc = testing::RunCliBinary("generate --pairs-per-image 2 --out " + out + " " + flags, &err);
  EXPECT_NE(rc, 0) << flags;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_NE(err.find(model), std::string::npos) << err;
  EXPECT_FALSE(HasSample(out)) << "a sample was written for " << flags;
}

TEST(ModelCli, MissingFileAndNotAModelFailAtStartUp) {
  FA_REQUIRE_SHARED_DATA(data);
  const std::string photo = data + "/photos/coffee.png";
  const std::string dir = testing::MakeTempDir("bad-models");
  ExpectStartUpError(photo + " --depth-model " + dir + "/missing.onnx --depth-model-kind tcmonodepth",
                     dir + "/missing.onnx");
  std::ofstream(dir + "/junk.onnx") << "not an ONNX protobuf at all";
  ExpectStartUpError(photo + " --depth-model " + dir + "/junk.onnx --depth-model-kind tcmonodepth", dir + "/junk.onnx");
  std::ofstream(dir + "/junk.pt") << "not a zip archive";
  ExpectStartUpError(photo + " --inpaint-model " + dir + "/junk.pt", dir + "/junk.pt");
  ExpectStartUpError(photo + " --objects 1 --seg-model " + dir + "/junk.pt --seg-model-kind maskrcnn", dir + "/junk.pt");
  ExpectStartUpError(photo + " --mpi-model " + dir + "/missing.pt", dir + "/missing.pt");
}

TEST(ModelCli, AModelWithTheWrongOutputShapeFailsAtStartUp) {
  FA_REQUIRE_SHARED_DATA(data);
  if (!HaveTorch()) GTEST_SKIP() << "built without LibTorch: wrong-shape TorchScript models cannot be made";
  const std::string photo = data + "/photos/coffee.png";
  const std::string dir = testing::MakeTempDir("bad-shape");
  SaveTorchScriptModule("def forward(self, x):\n    return x[:, 0:2]\n", dir + "/two_maps.pt");
  ExpectStartUpError(photo + " --depth-model " + dir + "/two_maps.pt --depth-model-kind depth-anything-v2@28x28",
                     dir + "/two_maps.pt");
  SaveTorchScriptModule("def forward(self, image, mask):\n    return image[:, 0:1]\n", dir + "/one_channel.pt");
  ExpectStartUpError(photo + " --inpaint-model " + dir + "/one_channel.pt", dir + "/one_channel.pt");
  SaveTorchScriptModule("def forward(self, x):\n    return x, x, x\n", dir + "/seg3.pt");
  ExpectStartUpError(photo + " --objects 1 --seg-model " + dir + "/seg3.pt --seg-model-kind generic", dir + "/seg3.pt");
  SaveTorchScriptModule("def forward(self, image, disp, planes):\n    return image\n", dir + "/mpi.pt");
  ExpectStartUpError(photo + " --mpi-model " + dir + "/mpi.pt", dir + "/mpi.pt");
}

// All four model kinds in one run: depth (ONNX), instance labels, inpainting and the MPI (TorchScript
// modules made here). Hole pixels of img2 carry the inpainting model's colour.
TEST(ModelCli, SegmentationInpaintingAndMpiModelsRunInTheGenerator) {
  FA_REQUIRE_SHARED_DATA(data);
  if (!HaveTorch()) GTEST_SKIP() << "built without LibTorch: TorchScript models cannot run";
  const std::string dir = testing::MakeTempDir("all-models");
  SaveTorchScriptModule(R"(
def forward(self, x):
    h = x.size(2)
    w = x.size(3)
    rows = torch.arange(h).view(1, 1, h, 1).expand(1, 1, h, w)
    cols = torch.arange(w).view(1, 1, 1, w).expand(1, 1, h, w)
    return ((rows > h // 3) & (rows < 2 * h // 3) & (cols > w // 3) & (cols < 2 * w // 3)).float()
)", dir + "/seg.pt");
  SaveTorchScriptModule(R"(
def forward(self, image, mask):
    return torch.tensor([0.2, 0.4, 0.6]).view(1, 3, 1, 1) * mask + image * (1.0 - mask)
)", dir + "/lama.pt");
  SaveTorchScriptModule(R"(
def forward(self, image, disp, planes):
    n = planes.size(1)
    h = image.size(2)
    w = image.size(3)
    idx = torch.argmin((disp - planes.view(1, n, 1, 1)).abs(), dim=1, keepdim=True)
    density = (torch.arange(n).view(1, n, 1, 1) == idx).float() * 1000.0
    return image.unsqueeze(1).expand(1, n, 3, h, w), density.unsqueeze(2)
)", dir + "/mpi.pt");
  const std::string out = dir + "/out";
  std::string err;
  const int rc = testing::RunCliBinary(
      "generate " + data + "/photos/coffee.png --depth-model " + data + kTcModel + " --depth-model-kind tcmonodepth" +
          " --objects 1 --seg-model " + dir + "/seg.pt --seg-model-kind generic --inpaint-model " + dir +
          "/lama.pt --mpi-model " + dir + "/mpi.pt --planes 16 --motion 0.3,0,0,0,0,0 -q --out " + out,
      &err);
  ASSERT_EQ(rc, 0) << err;
  const std::string s = out + "/coffee_000";
  const cv::Mat3b img2 = ReadPhoto(s + "/img2.png");
  const cv::Mat hole = DecodeImageFile(s + "/hole.png");
  ASSERT_EQ(hole.size(), img2.size());
  const int holes = cv::countNonZero(hole);
  ASSERT_GT(holes, 0) << "a sideways motion of 0.3 should uncover something";
  int painted = 0;
  for (int y = 0; y < hole.rows; ++y)
    for (int x = 0; x < hole.cols; ++x)
      if (hole.at<uchar>(y, x) && img2(y, x) == cv::Vec3b(153, 102, 51)) ++painted;
  EXPECT_EQ(painted, holes);
  std::ifstream manifest(out + "/manifest.jsonl");
  std::string line;
  ASSERT_TRUE(std::getline(manifest, line));
  EXPECT_NE(line.find("model:tcmonodepth"), std::string::npos) << line;
}

}  // namespace
}  // namespace fa
