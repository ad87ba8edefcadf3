// The TorchScript plumbing, end to end, with tiny models the tests compile themselves (their outputs
// are known functions of the input), and the Mask R-CNN export script. Skips without LibTorch.
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "flowanything/generator/pair_generator.h"
#include "flowanything/geometry/intrinsics.h"
#include "flowanything/models/inference_engine.h"
#include "flowanything/models/network_models.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

#define FA_REQUIRE_TORCH() \
  if (!HaveTorch()) GTEST_SKIP() << "built without LibTorch (FLOWANYTHING_WITH_TORCH=OFF): TorchScript test skipped"

std::shared_ptr<const InferenceEngine> Compile(const std::string& name, const std::string& source, int threads = 1) {
  const std::string path = testing::MakeTempDir("ts") + "/" + name + ".pt";
  SaveTorchScriptModule(source, path);
  return std::shared_ptr<const InferenceEngine>(LoadEngine(path, threads));
}

// R = 3x + 2y, G = 100 + y, B = 10 + x: channel order, orientation and cropping all show.
cv::Mat3b Coded(int w, int h) {
  cv::Mat3b m(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m(y, x) = cv::Vec3b(uchar(10 + x), uchar(100 + y), uchar(3 * x + 2 * y));
  return m;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

DepthPreset TestPreset(bool rgb) {
  DepthPreset d;
  d.name = "test";
  d.input.fit = InputSpec::Fit::kPad;
  d.input.multiple = 14;
  d.input.rgb = rgb;
  d.input.scale = 1.0 / 255;
  d.input.mean = {0.485, 0.456, 0.406};
  d.input.std = {0.229, 0.224, 0.225};
  return d;
}

const char* kFirstChannel = R"(
def forward(self, x):
    assert x.size(2) % 14 == 0 and x.size(3) % 14 == 0
    return x[:, 0:1]
)";

TEST(TorchScriptDepth, PadsToTheMultipleNormalisesAndCropsBackInPlace) {
  FA_REQUIRE_TORCH();
  const NetworkDepth depth(Compile("first", kFirstChannel), TestPreset(/*rgb=*/true));
  const cv::Mat3b img = Coded(30, 17);  // padded to 42 x 28 inside
  const cv::Mat1f raw = depth.Raw(img);
  ASSERT_EQ(raw.size(), img.size());
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      ASSERT_NEAR(raw(y, x), (img(y, x)[2] / 255.0 - 0.485) / 0.229, 1e-5) << x << "," << y;  // R, unflipped
}

TEST(TorchScriptDepth, ChannelOrderIsTheDeclaredOne) {
  FA_REQUIRE_TORCH();
  const NetworkDepth depth(Compile("first", kFirstChannel), TestPreset(/*rgb=*/false));
  const cv::Mat3b img = Coded(16, 12);
  const cv::Mat1f raw = depth.Raw(img);
  EXPECT_NEAR(raw(3, 5), (img(3, 5)[0] / 255.0 - 0.485) / 0.229, 1e-5);  // B first in BGR order
}

TEST(TorchScriptDepth, RelativeOutputMapsLikeAnInverseDepthFile) {
  FA_REQUIRE_TORCH();
  const NetworkDepth depth(Compile("first", kFirstChannel), TestPreset(true));
  const cv::Mat3b img = Coded(30, 17);
  const cv::Mat1f raw = depth.Raw(img);
  const SceneDepth d = depth.Estimate(img, "coded");
  double lo, hi;
  cv::minMaxLoc(raw, &lo, &hi);
  EXPECT_FALSE(d.metric);
  EXPECT_DOUBLE_EQ(d.p_min, kRelativePMin);
  EXPECT_DOUBLE_EQ(d.p_max, kRelativePMax);
  // DESIGN.md 2: [min, max] affinely to [0.001, 1], larger output = nearer.
  for (int y = 0; y < img.rows; y += 4)
    for (int x = 0; x < img.cols; x += 5)
      EXPECT_NEAR(d.disparity(y, x), kRelativePMin + (raw(y, x) - lo) / (hi - lo) * (1 - kRelativePMin), 2e-3);
}

TEST(TorchScriptDepth, MetricOutputIsDepthInScaleUnits) {
  FA_REQUIRE_TORCH();
  DepthPreset p = TestPreset(true);
  p.output = DepthKind::kDepth;
  const NetworkDepth depth(Compile("metric", R"(
def forward(self, x):
    return x[:, 0:1] * 0.0 + 4.0
)"), p);
  const SceneDepth d = depth.Estimate(Coded(20, 10), "coded");
  EXPECT_TRUE(d.metric);
  EXPECT_NEAR(d.disparity(5, 7), 0.25, 1e-6);
}

TEST(TorchScriptDepth, AWrongOutputShapeIsAnErrorNamingTheModel) {
  FA_REQUIRE_TORCH();
  const auto engine = Compile("twomaps", R"(
def forward(self, x):
    return x[:, 0:2]
)");
  const NetworkDepth depth(engine, TestPreset(true));
  const std::string e = ErrorOf([&] { depth.Raw(Coded(20, 10)); });
  EXPECT_NE(e.find(engine->path()), std::string::npos) << e;
  EXPECT_NE(e.find("1x2x"), std::string::npos) << e;
}

TEST(TorchScriptEngine, NotAModelAndThreadsAreExplicit) {
  FA_REQUIRE_TORCH();
  const std::string path = testing::MakeTempDir("ts") + "/junk.pt";
  std::ofstream(path) << "this is not a TorchScript archive\n";
  const std::string e = ErrorOf([&] { LoadEngine(path, 1); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  EXPECT_EQ(Compile("first", kFirstChannel, 2)->threads(), 2);
}

TEST(TorchScriptSegmentation, MasksAndScoresBecomeInstancesWithThresholdAndMinArea) {
  FA_REQUIRE_TORCH();
  SegOptions o;
  o.score_threshold = 0.5;
  o.min_area = 0.01;
  // On the padded grid (64 x 32 for a 40 x 30 photo): mask 0 = columns < 32 (score 0.9), mask 1 =
  // everything (0.2, below the threshold), mask 2 = one pixel (0.95, below the minimum area).
  const NetworkSegmenter seg(Compile("masks", R"(
def forward(self, x):
    h = x.size(2)
    w = x.size(3)
    cols = torch.arange(w).view(1, 1, w).expand(1, h, w)
    rows = torch.arange(h).view(1, h, 1).expand(1, h, w)
    left = (cols < 32).float()
    everything = torch.ones(1, h, w)
    dot = ((cols == 35) & (rows == 3)).float()
    return torch.cat([left, everything, dot], 0), torch.tensor([0.9, 0.2, 0.95])
)"), FindSegPreset("generic"), o);
  const cv::Mat1i ids = seg.Segment(Coded(40, 30), "coded");
  ASSERT_EQ(ids.size(), cv::Size(40, 30));
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x) ASSERT_EQ(ids(y, x), x < 32 ? 1 : 0) << x << "," << y;
}

TEST(TorchScriptSegmentation, ALabelImageIsRenumbered) {
  FA_REQUIRE_TORCH();
  const NetworkSegmenter seg(Compile("labels", R"(
def forward(self, x):
    h = x.size(2)
    w = x.size(3)
    rows = torch.arange(h).view(1, 1, h, 1).expand(1, 1, h, w)
    return (rows >= 16).float() * 5.0
)"), FindSegPreset("generic"), SegOptions{});
  const cv::Mat1i ids = seg.Segment(Coded(40, 30), "coded");
  EXPECT_EQ(ids(15, 3), 0);
  EXPECT_EQ(ids(16, 3), 1);
  EXPECT_EQ(ids(29, 39), 1);
}

TEST(TorchScriptInpainting, OnlyHolePixelsChangeAndTheMaskIsAligned) {
  FA_REQUIRE_TORCH();
  // Holes get RGB (0.2, 0.4, 0.6); everything else comes back inverted, which must not leak out.
  const NetworkInpainter inpainter(Compile("lama", R"(
def forward(self, image, mask):
    assert image.size(2) % 8 == 0 and image.size(3) % 8 == 0
    assert mask.size(1) == 1 and mask.size(2) == image.size(2)
    fill = torch.tensor([0.2, 0.4, 0.6]).view(1, 3, 1, 1)
    return fill * mask + (1.0 - image) * (1.0 - mask)
)"));
  const cv::Mat3b img = Coded(37, 21);
  cv::Mat1b hole(img.size(), uchar(0));
  hole(cv::Rect(30, 15, 7, 6)).setTo(1);  // touches the right and bottom edges
  hole(cv::Rect(3, 2, 4, 3)).setTo(1);
  const cv::Mat3b out = inpainter.Fill(img, hole, cv::Mat1f(img.size(), 1.f));
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      if (hole(y, x)) ASSERT_EQ(out(y, x), cv::Vec3b(153, 102, 51)) << x << "," << y;
      else ASSERT_EQ(out(y, x), img(y, x)) << x << "," << y;
    }
}

TEST(TorchScriptInpainting, AWrongOutputSizeIsAnErrorNamingTheModel) {
  FA_REQUIRE_TORCH();
  const auto engine = Compile("crop", R"(
def forward(self, image, mask):
    return image[:, :, 0:8, 0:8]
)");
  const NetworkInpainter inpainter(engine);
  cv::Mat1b hole(21, 37, uchar(0));
  hole(4, 4) = 1;
  const std::string e = ErrorOf([&] { inpainter.Fill(Coded(37, 21), hole, cv::Mat1f(21, 37, 1.f)); });
  EXPECT_NE(e.find(engine->path()), std::string::npos) << e;
}

// Colour = the photo on every plane; density 1000 on the plane nearest each pixel's disparity.
const char* kOneHotMpi = R"(
def forward(self, image, disp, planes):
    n = planes.size(1)
    h = image.size(2)
    w = image.size(3)
    colour = image.unsqueeze(1).expand(1, n, 3, h, w)
    d = (disp - planes.view(1, n, 1, 1)).abs()
    idx = torch.argmin(d, dim=1, keepdim=True)
    ar = torch.arange(n).view(1, n, 1, 1)
    density = (ar == idx).float() * 1000.0
    return colour, density.unsqueeze(2)
)";

TEST(TorchScriptMpi, PlanesColourAndDensityBecomeTheMpiAndRenderBackThePhoto) {
  FA_REQUIRE_TORCH();
  const auto mpi_model = std::make_shared<const NetworkMpi>(Compile("mpi", kOneHotMpi));
  const cv::Mat3b img = Coded(40, 30);
  SceneDepth depth;
  depth.disparity = cv::Mat1f(img.size(), 1.f);
  depth.disparity(cv::Rect(20, 0, 20, 30)).setTo(kRelativePMin);  // right half far
  depth.p_min = kRelativePMin;
  depth.p_max = kRelativePMax;
  const std::vector<float> planes = PlaneDepthsUniformInDisparity(8, depth.p_min, depth.p_max);
  const Mpi mpi = mpi_model->Build(img, depth, planes);
  ASSERT_EQ(mpi.planes.size(), 8u);
  ASSERT_EQ(mpi.width, 40);
  ASSERT_EQ(mpi.height, 30);
  for (int n = 0; n < 8; ++n) EXPECT_FLOAT_EQ(mpi.planes[n].depth, planes[n]);
  const Rgba* near = mpi.planes[0].At(5, 7);
  ASSERT_NE(near, nullptr);
  EXPECT_NEAR((*near)[3], 1.f, 1e-4);  // 1 - exp(-delta * 1000)
  for (int c = 0; c < 3; ++c) EXPECT_NEAR((*near)[c], img(7, 5)[c], 0.01);
  EXPECT_TRUE(mpi.planes[0].At(30, 7) == nullptr || (*mpi.planes[0].At(30, 7))[3] < 1e-4);
  const Rgba* far = mpi.planes[7].At(30, 7);
  ASSERT_NE(far, nullptr);
  EXPECT_NEAR((*far)[3], 1.f, 1e-4);
  // The generator renders it with the built-in renderer: no motion gives the photo back.
  GeneratorOptions o;
  o.planes = 8;
  o.mpi_model = mpi_model;
  const ImageScene scene(img, depth, Intrinsics::FromHorizontalFov(40, 30, 60), o);
  const Pair pair = scene.Render(Rigid3{});
  double max_diff = 0;
  cv::Mat diff;
  cv::absdiff(pair.img2, img, diff);
  cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
  EXPECT_LE(max_diff, 1);
}

TEST(TorchScriptMpi, AWrongPlaneCountIsAnErrorNamingTheModel) {
  FA_REQUIRE_TORCH();
  const auto engine = Compile("mpi_short", R"(
def forward(self, image, disp, planes):
    n = planes.size(1) - 1
    h = image.size(2)
    w = image.size(3)
    return image.unsqueeze(1).expand(1, n, 3, h, w), torch.ones(1, n, 1, h, w)
)");
  const NetworkMpi mpi_model(engine);
  SceneDepth depth;
  depth.disparity = cv::Mat1f(30, 40, 0.5f);
  depth.p_min = kRelativePMin;
  depth.p_max = kRelativePMax;
  const std::string e = ErrorOf([&] { mpi_model.Build(Coded(40, 30), depth, PlaneDepthsUniformInDisparity(8, 0.001, 1)); });
  EXPECT_NE(e.find(engine->path()), std::string::npos) << e;
  EXPECT_NE(e.find("1x7x3x"), std::string::npos) << e;
}

// Runs a tools/export/ script with Debian's Python; "" when that Python lacks torch/torchvision.
std::string Export(const std::string& script, const std::string& args, const std::string& out, std::string* skip) {
  const std::string log = out + ".log";
  const std::string cmd = "/usr/bin/python3 " FA_SOURCE_DIR "/tools/export/" + script + " " + args + " --out " + out +
                          " > " + log + " 2>&1";
  if (std::system(cmd.c_str()) == 0) return out;
  std::ifstream f(log);
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (text.find("No module named") != std::string::npos || !std::filesystem::exists("/usr/bin/python3")) {
    *skip = "/usr/bin/python3 cannot import torch and torchvision (python3-torch, python3-torchvision): export test skipped";
    return "";
  }
  ADD_FAILURE() << script << " failed: " << text;
  return "";
}

#define FA_EXPORT(var, script, args, file)                                              \
  std::string var##_skip;                                                               \
  const std::string var = Export(script, args, testing::MakeTempDir("export") + "/" file, &var##_skip); \
  if (!var##_skip.empty()) GTEST_SKIP() << var##_skip;                                  \
  ASSERT_FALSE(var.empty())

// tools/export/export_maskrcnn.py builds torchvision's Mask R-CNN with random weights, scripts it to
// the segmentation contract and saves it; LibTorch here loads and runs it (the export path, proven).
TEST(TorchScriptExport, MaskRcnnFromTheScriptLoadsAndSegments) {
  FA_REQUIRE_TORCH();
  FA_EXPORT(out, "export_maskrcnn.py", "--arch tiny --random", "tiny_maskrcnn.pt");
  SegOptions o;
  o.score_threshold = 0.0;
  o.min_area = 0.0;
  const NetworkSegmenter seg(std::shared_ptr<const InferenceEngine>(LoadEngine(out, 2)), FindSegPreset("maskrcnn"), o);
  const cv::Mat1i ids = seg.Segment(Coded(96, 64), "coded");
  ASSERT_EQ(ids.size(), cv::Size(96, 64));
  double lo, hi;
  cv::minMaxLoc(ids, &lo, &hi);
  EXPECT_GE(lo, 0);
  EXPECT_LE(hi, 10);  // box_detections_per_img of the tiny model
}

// A transformer (torchvision's ViT encoder, 14-pixel patches) traced by the Depth-Anything V2 script:
// OpenCV 4.6 cannot import such graphs, LibTorch runs it through the depth-anything-v2 preset.
TEST(TorchScriptExport, DepthAnythingScriptsTracedTransformerRunsThroughThePreset) {
  FA_REQUIRE_TORCH();
  FA_EXPORT(out, "export_depth_anything_v2.py", "--standin --width 56 --height 42", "da_standin.pt");
  const NetworkDepth depth(std::shared_ptr<const InferenceEngine>(LoadEngine(out, 2)),
                           FindDepthPreset("depth-anything-v2@56x42"));
  const cv::Mat3b img = Coded(80, 60);
  const cv::Mat1f raw = depth.Raw(img);
  ASSERT_EQ(raw.size(), img.size());
  EXPECT_TRUE(cv::checkRange(raw));
  EXPECT_EQ(depth.Estimate(img, "coded").disparity.size(), img.size());
}

// The AdaMPI script's wrapper (scripted around a traced network, resizing inside) on its stand-in:
// any input size works, and the network's own plane disparities become the MPI's planes.
TEST(TorchScriptExport, AdaMpiScriptsWrapperAcceptsAnySizeAndGivesItsOwnPlanes) {
  FA_REQUIRE_TORCH();
  FA_EXPORT(out, "export_adampi.py", "--standin --planes 4 --width 64 --height 48", "adampi_standin.pt");
  const NetworkMpi mpi_model(std::shared_ptr<const InferenceEngine>(LoadEngine(out, 2)));
  SceneDepth depth;
  depth.disparity = cv::Mat1f(30, 40, 0.5f);
  depth.p_min = kRelativePMin;
  depth.p_max = kRelativePMax;
  const Mpi mpi = mpi_model.Build(Coded(40, 30), depth, PlaneDepthsUniformInDisparity(8, 0.001, 1));
  ASSERT_EQ(mpi.planes.size(), 4u);  // the model's planes, not the run's 8
  EXPECT_EQ(mpi.width, 40);
  EXPECT_EQ(mpi.height, 30);
  // AdaMPI's planes: linspace(1, 0.001, S + 2)[1:-1] in disparity.
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(mpi.planes[i].depth, 1.0 / (1.0 - (i + 1) * 0.999 / 5), 1e-4) << i;
}

}  // namespace
}  // namespace fa
