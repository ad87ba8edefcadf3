// Moving objects (DESIGN.md section 5): per-segment motion, depth-ordered compositing, holes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flowanything/generator/pair_generator.h"
#include "flowanything/eval/agreement.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/scene/demo_scene.h"
#include "flowanything/testing/test_data.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

constexpr int kW = 320, kH = 240;
const Intrinsics kK = Intrinsics::FromHorizontalFov(kW, kH, 60);

cv::Vec2d Project(const Rigid3& m, double x, double y, double z) {
  const cv::Vec3d X = m.Apply(kK.KInv() * cv::Vec3d(x, y, 1) * z);
  return {kK.fx * X[0] / X[2] + kK.cx, kK.fy * X[1] / X[2] + kK.cy};
}

// A far textured wall at 8 m and near textured boxes (instances 1, 2, ...) at the given depths.
struct BoxScene {
  cv::Mat3b image;
  cv::Mat1f depth;
  cv::Mat1i instances;
};
BoxScene MakeBoxScene(const std::vector<std::pair<cv::Rect, float>>& boxes) {
  BoxScene s{MakeTexture(kW, kH, 21), cv::Mat1f(kH, kW, 8.f), cv::Mat1i(kH, kW, 0)};
  for (size_t i = 0; i < boxes.size(); ++i) {
    const auto& [r, z] = boxes[i];
    MakeTexture(kW, kH, 30 + i)(r).copyTo(s.image(r));
    s.depth(r).setTo(z);
    s.instances(r).setTo(static_cast<int>(i) + 1);
  }
  return s;
}

ImageScene MakeScene(const BoxScene& b, int objects, std::map<int, Rigid3> own = {}, const std::string& inpaint = "pullpush") {
  GeneratorOptions o;
  o.objects.pick.max_objects = objects;
  o.objects.explicit_own = std::move(own);
  o.inpainter = MakeInpainter(inpaint);
  return ImageScene(b.image, MakeSceneDepth(b.depth, DepthKind::kDepth, 1.0, "boxes"), kK, o, b.instances);
}

const cv::Rect kBox(120, 80, 70, 60);
const Rigid3 kCamera = Rigid3::FromEuler(0.15, -0.05, 0.1, 0, 0.01, 0);
const Rigid3 kOwn = Rigid3::FromEuler(-0.35, 0.1, 0.05, 0, 0, 0);

TEST(Objects, FlowIsTheObjectsMotionInsideTheMaskAndTheCamerasOutside) {
  const BoxScene b = MakeBoxScene({{kBox, 2.f}});
  const ImageScene scene = MakeScene(b, 1, {{1, kOwn}});
  PairMotion m = scene.MotionFor(1);
  m.camera = kCamera;
  const Pair p = scene.Render(m);
  ASSERT_EQ(p.segments.size(), 2u);
  // A translation-only own motion composes as camera * own, whatever the centroid.
  const Rigid3 expect = kCamera * kOwn;
  EXPECT_LT(cv::norm(p.segments[1].motion.R - expect.R) + cv::norm(p.segments[1].motion.t - expect.t), 1e-12);
  double worst_in = 0, worst_out = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      ASSERT_TRUE(p.valid(y, x));
      const bool in = kBox.contains({x, y});
      const cv::Vec2d t = Project(in ? expect : kCamera, x, y, in ? 2.0 : 8.0);
      const double e = std::max(std::abs(x + p.flow(y, x)[0] - t[0]), std::abs(y + p.flow(y, x)[1] - t[1]));
      (in ? worst_in : worst_out) = std::max(in ? worst_in : worst_out, e);
    }
  EXPECT_LT(worst_in, 0.01);
  EXPECT_LT(worst_out, 0.01);
}

// The largest error, px, over `box` of the pair's flow against `motion` applied at depth1.
double WorstFlowError(const Pair& p, const Rigid3& motion, const cv::Rect& box) {
  double worst = 0;
  for (int y = box.y; y < box.br().y; ++y)
    for (int x = box.x; x < box.br().x; ++x) {
      const cv::Vec2d t = Project(motion, x, y, p.depth1(y, x));
      worst = std::max({worst, std::abs(x + p.flow(y, x)[0] - t[0]), std::abs(y + p.flow(y, x)[1] - t[1])});
    }
  return worst;
}

// The box's outer 4 px carry the wall's depth, as a monocular depth map blurred across a silhouette
// does. The object is held to its slab (scene/object_depth.h: 70 px wide at 2 m is 0.505 m, so
// depths 1.747..2.253 m) and no farther than its interior, all at 2 m. depth1 says so, and the flow
// is exact for that depth.
TEST(Objects, AnObjectsRampedBorderKeepsItsInteriorsDepthAndItsFlowIsExactForIt) {
  BoxScene b = MakeBoxScene({{kBox, 2.f}});
  const cv::Rect inner(kBox.x + 4, kBox.y + 4, kBox.width - 8, kBox.height - 8);
  cv::Mat1f ramp(kBox.size(), 8.f);
  b.depth(inner).copyTo(ramp(cv::Rect(4, 4, inner.width, inner.height)));
  ramp.copyTo(b.depth(kBox));
  const ImageScene scene = MakeScene(b, 1, {{1, kOwn}});
  PairMotion m = scene.MotionFor(1);
  m.camera = kCamera;
  const Pair p = scene.Render(m);
  ASSERT_EQ(p.segments.size(), 2u);
  // The box's interior (eroded by 60 / 8 = 7 px) is all at depth 2, nearer than the slab's back.
  EXPECT_NEAR(p.depth1(kBox.y, kBox.x), 2.0, 1e-4) << "the ring stops at the interior's depth";
  EXPECT_NEAR(p.depth1(kBox.y + 30, kBox.x + 35), 2.0, 1e-6) << "the body keeps its depth";
  EXPECT_NEAR(p.depth1(10, 10), 8.0, 1e-6) << "the background keeps its depth";
  EXPECT_LT(WorstFlowError(p, kCamera * kOwn, kBox), 0.01) << "largest flow error on the object, px";
}

// With --missing-depth farthest an object's pixels without a depth value are rendered at the
// farthest neighbour's depth, here the wall's: they take the depth of the object's nearest interior
// pixel (none of them counts in its median or interior), on its edge and deeper inside than
// e = 60 / 8 = 7 px alike, so they move with it; the flow is that of the depth they are given.
TEST(Objects, AnObjectsPixelsWithoutDepthRenderedAtTheFarthestAreHeldToItsDepth) {
  BoxScene b = MakeBoxScene({{kBox, 2.f}});
  b.depth(cv::Rect(kBox.x, kBox.y + 20, 16, 6)).setTo(0.f);  // unknown, from the box's left edge in
  GeneratorOptions o;
  o.objects.pick.max_objects = 1;
  o.objects.explicit_own = {{1, kOwn}};
  o.inpainter = MakeInpainter("pullpush");
  o.missing_depth = MissingDepth::kFarthest;
  const ImageScene scene(b.image, MakeSceneDepth(b.depth, DepthKind::kDepth, 1.0, "boxes"), kK, o, b.instances);
  PairMotion m = scene.MotionFor(1);
  m.camera = kCamera;
  const Pair p = scene.Render(m);
  ASSERT_EQ(p.segments.size(), 2u);
  EXPECT_NEAR(p.depth1(kBox.y + 22, kBox.x), 2.0, 1e-4) << "an unknown pixel on the edge takes the box's depth";
  EXPECT_NEAR(p.depth1(kBox.y + 22, kBox.x + 12), 2.0, 1e-4) << "and one inside it";
  EXPECT_LT(WorstFlowError(p, kCamera * kOwn, kBox), 0.01) << "largest flow error on the object, px";
}

TEST(Objects, AnObjectWithoutOwnMotionMovesWithTheScene) {
  const BoxScene b = MakeBoxScene({{kBox, 2.f}});
  const Pair with = MakeScene(b, 1, {{1, Rigid3::Identity()}}).Render(kCamera);
  const Pair without = MakeScene(b, 0).Render(kCamera);
  EXPECT_LT(cv::norm(with.flow, without.flow, cv::NORM_INF), 1e-4);
}

TEST(Objects, OccIsExactlyTheBackgroundTheObjectCoversAndHolesOnlyWhereItWas) {
  const BoxScene b = MakeBoxScene({{kBox, 2.f}});
  const ImageScene scene = MakeScene(b, 1, {{1, kOwn}});
  PairMotion m = scene.MotionFor(1);
  m.camera = kCamera;
  const Pair p = scene.Render(m);
  const Rigid3 obj = p.segments[1].motion;
  auto footprint = [&](const Rigid3& motion) {
    std::vector<cv::Point2f> q;
    for (const cv::Point2d c : {cv::Point2d(kBox.x - 0.5, kBox.y - 0.5), cv::Point2d(kBox.br().x - 0.5, kBox.y - 0.5),
                                cv::Point2d(kBox.br().x - 0.5, kBox.br().y - 0.5), cv::Point2d(kBox.x - 0.5, kBox.br().y - 0.5)}) {
      const cv::Vec2d t = Project(motion, c.x, c.y, 2.0);
      q.emplace_back(static_cast<float>(t[0]), static_cast<float>(t[1]));
    }
    return q;
  };
  const auto now = footprint(obj);  // where it is
  int wrong = 0, occluded = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const bool in = kBox.contains({x, y});
      const cv::Vec2d t = Project(in ? obj : kCamera, x, y, in ? 2.0 : 8.0);
      const bool out = t[0] < 0 || t[1] < 0 || t[0] > kW - 1 || t[1] > kH - 1;
      const double d = cv::pointPolygonTest(now, cv::Point2f(static_cast<float>(t[0]), static_cast<float>(t[1])), true);
      const double to_frame = std::min({t[0], t[1], kW - 1 - t[0], kH - 1 - t[1]});
      if (std::abs(d) < 2.0 || std::abs(to_frame) < 1e-3) continue;
      // Occluded: out of frame, behind the box now, or landing on filled pixels (half or more of its
      // bilinear weight on the fill mask: img2 shows the filler there, not the point).
      double on_fill = 0;
      if (!out) {
        const int ix = std::min(static_cast<int>(t[0]), kW - 2), iy = std::min(static_cast<int>(t[1]), kH - 2);
        const double fx = t[0] - ix, fy = t[1] - iy;
        on_fill = (p.hole(iy, ix) ? (1 - fx) * (1 - fy) : 0) + (p.hole(iy, ix + 1) ? fx * (1 - fy) : 0) +
                  (p.hole(iy + 1, ix) ? (1 - fx) * fy : 0) + (p.hole(iy + 1, ix + 1) ? fx * fy : 0);
        if (std::abs(on_fill - 0.5) < 0.05) continue;  // at the threshold: rounding decides
      }
      const bool expect = out || (!in && d > 0) || on_fill > 0.5;
      occluded += expect && !out && on_fill <= 0.5;
      wrong += (p.occ(y, x) != 0) != expect;
    }
  EXPECT_GT(occluded, 300);
  EXPECT_EQ(wrong, 0);
  // Holes (fill pixels): only background the source never showed (its preimage on the background
  // plane lies under the box, and the object is not there now) or content entering the frame
  // (target pixels whose background preimage lies outside the source). The filler fills both.
  ASSERT_GT(cv::countNonZero(p.hole), 0);
  const cv::Matx33d h_inv = (kK.K() * (kCamera.R + cv::Matx33d(0, 0, kCamera.t[0] / 8, 0, 0, kCamera.t[1] / 8, 0, 0, kCamera.t[2] / 8)) * kK.KInv()).inv();
  int stray = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      if (!p.hole(y, x)) continue;
      const cv::Point2f q(static_cast<float>(x), static_cast<float>(y));
      const cv::Vec3d s = h_inv * cv::Vec3d(x, y, 1);
      const double sx = s[0] / s[2], sy = s[1] / s[2];
      const bool under_box = sx > kBox.x - 2 && sy > kBox.y - 2 && sx < kBox.br().x + 1 && sy < kBox.br().y + 1;
      const bool vacated = under_box && cv::pointPolygonTest(now, q, true) < 2;
      const bool entering = sx < 1 || sy < 1 || sx > kW - 2 || sy > kH - 2;
      stray += !vacated && !entering;
    }
  EXPECT_EQ(stray, 0);
  EXPECT_GE(AgreementPsnr(p.img1, p.img2, p.flow, p.valid, p.occ), 30.0);
}

TEST(Objects, WhereTwoObjectsCrossTheNearerIsSeenWhicheverItsIndex) {
  // Object A (z = 2) moves right, B (z = 4) moves left: they overlap in the target.
  const cv::Rect a(60, 90, 60, 60), bb(200, 80, 60, 70);
  for (bool a_first : {true, false}) {
    const BoxScene s = a_first ? MakeBoxScene({{a, 2.f}, {bb, 4.f}}) : MakeBoxScene({{bb, 4.f}, {a, 2.f}});
    GeneratorOptions o;
    o.objects.pick.max_objects = 2;
    const ImageScene scene(s.image, MakeSceneDepth(s.depth, DepthKind::kDepth, 1.0, "boxes"), kK, o, s.instances);
    PairMotion m = scene.MotionFor(1);
    m.camera = Rigid3::Identity();
    // Label of A among the chosen objects (largest first: B is larger, whatever its instance id).
    int label_a = 0;
    for (const SegmentRecord& r : scene.Render(Rigid3::Identity()).segments)
      if (r.instance == (a_first ? 1 : 2)) label_a = r.label;
    ASSERT_GT(label_a, 0);
    m.object_own[label_a - 1] = Rigid3::FromEuler(0.5, 0, 0, 0, 0, 0);
    m.object_own[2 - label_a] = Rigid3::FromEuler(-0.4, 0, 0, 0, 0, 0);
    const Pair p = scene.Render(m);
    // The overlap: target pixels inside both footprints.
    int overlap = 0, near_seen = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        // A's footprint moved by 0.5 m at 2 m: fx * 0.25 px; B's by -0.4 m at 4 m: fx * -0.1.
        const double ua = kK.fx * 0.25, ub = -kK.fx * 0.1;
        const bool in_a = x - ua >= a.x + 1 && x - ua <= a.br().x - 2 && y >= a.y + 1 && y <= a.br().y - 2;
        const bool in_b = x - ub >= bb.x + 1 && x - ub <= bb.br().x - 2 && y >= bb.y + 1 && y <= bb.br().y - 2;
        if (!(in_a && in_b)) continue;
        ++overlap;
        near_seen += std::abs(p.depth2(y, x) - 2.f) < 0.01f;
      }
    EXPECT_GT(overlap, 300) << "the objects must overlap in the target";
    EXPECT_EQ(near_seen, overlap) << "a_first=" << a_first;
    // The source pixels of B under A are occluded.
    EXPECT_GT(cv::countNonZero(p.occ & (p.labels == 3 - label_a)), 300);
  }
}

}  // namespace
}  // namespace fa

namespace fa {
namespace {

// The astronaut photo with a hand-drawn mask (person, helmet, shuttle model) and a synthetic
// depth, three moving objects, through the CLI.
TEST(Objects, AstronautWithThreeObjectsThroughTheCli) {
  FA_REQUIRE_SHARED_DATA(data);
  const std::string photo = data + "/photos/astronaut.png";
  const cv::Mat3b img = ReadPhoto(photo);
  const std::string dir = testing::MakeTempDir("astro");
  cv::Mat1b mask(img.size(), uchar(0));
  cv::ellipse(mask, {228, 105}, {72, 92}, 0, 0, 360, 1, cv::FILLED);  // head and hair
  cv::rectangle(mask, cv::Rect(120, 170, 190, 70), 1, cv::FILLED);      // neck ring and shoulders
  const std::vector<cv::Point> body = {{20, 511}, {28, 300}, {110, 235}, {335, 235}, {362, 330}, {380, 511}};
  cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{body}, 1);
  cv::circle(mask, {395, 445}, 115, 2, cv::FILLED);               // the helmet, in front
  cv::rectangle(mask, cv::Rect(355, 5, 110, 285), 3, cv::FILLED);  // the shuttle model
  WritePng(dir + "/mask.png", mask);
  cv::Mat1f inv(img.size(), 0.1f);  // relative inverse depth: wall far, person near, helmet nearest
  inv.setTo(0.6f, mask == 1);
  inv.setTo(0.9f, mask == 2);
  inv.setTo(0.35f, mask == 3);
  WritePfm(dir + "/depth.pfm", inv);
  const std::string out = dir + "/out";
  std::string err;
  ASSERT_EQ(testing::RunCliBinary("generate --image " + photo + " --depth " + dir + "/depth.pfm --mask " + dir +
                                      "/mask.png --objects 3 --inpaint depth -q --out " + out +
                                      // Moderate explicit motions (mean |F| about 25 px): the presets'
                                      // 40-65 px flows on this sharp photo sit at the resampling floor.
                                      " --motion 0.06,0.03,0.1,0,0.01,0 --object-motion 1:0.05,0,0.05,0,0,0.02"
                                      " --object-motion 2:-0.05,0.03,0,0.02,0,0 --object-motion 3:0.03,-0.02,0.05,0,0.03,0",
                                  &err),
            0)
      << err;
  std::ifstream f(out + "/manifest.jsonl");
  std::string line;
  int n = 0;
  while (std::getline(f, line)) {
    const auto j = nlohmann::json::parse(line);
    ++n;
    EXPECT_EQ(j["objects"], 3);
    ASSERT_EQ(j["segments"].size(), 4u);
    ASSERT_TRUE(j["files"].contains("hole"));
    ASSERT_TRUE(j["files"].contains("occ"));
    const auto file = [&](const char* role) { return out + "/" + j["files"][role].get<std::string>(); };
    const cv::Mat3b img1 = ReadPhoto(file("img1")), img2 = ReadPhoto(file("img2"));
    const cv::Mat2f flow = ReadFlo(file("flow"));
    const cv::Mat1b valid = cv::imread(file("valid"), cv::IMREAD_GRAYSCALE) / 255;
    const cv::Mat1b occ = cv::imread(file("occ"), cv::IMREAD_GRAYSCALE) / 255;
    const double psnr = AgreementPsnr(img1, img2, flow, valid, occ);
    std::cout << "[ agreement ] astronaut, 3 objects, " << j["id"] << ": " << psnr << " dB, holes "
              << j["stats"]["hole_fraction"] << ", occluded " << j["stats"]["occluded_fraction"] << "\n";
    EXPECT_GE(psnr, 30.0);
  }
  EXPECT_EQ(n, 1);
}

TEST(Objects, BadMasksAndObjectIdsFailCleanly) {
  const std::string dir = testing::MakeTempDir("badmask");
  const DemoScene s = MakeDemoScene(160, 120);
  WritePng(dir + "/a.png", s.image);
  WritePfm(dir + "/a.pfm", s.depth);
  WritePng(dir + "/small.png", cv::Mat1b(10, 10, uchar(1)));
  WriteFileBytes(dir + "/junk.png", "not a png", 9);
  cv::Mat1b two(120, 160, uchar(0));
  two(cv::Rect(10, 10, 30, 30)).setTo(1);
  two(cv::Rect(80, 10, 30, 30)).setTo(2);
  WritePng(dir + "/two.png", two);
  const std::string in = " --image " + dir + "/a.png --depth " + dir + "/a.pfm --depth-kind depth --objects 3";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {in + " --mask " + dir + "/small.png", "small.png"},
      {in + " --mask " + dir + "/junk.png", "junk.png"},
      {in + " --mask " + dir + "/nope.png", "nope.png"},
      {in + " --mask " + dir + "/two.png --object-motion 3:0.1,0,0,0,0,0", "--object-motion 3"},
  };
  for (const auto& [args, must_name] : cases) {
    const std::string out = dir + "/out";
    std::string err;
    EXPECT_NE(testing::RunCliBinary("generate" + args + " --out " + out, &err), 0) << args;
    EXPECT_NE(err.find(must_name), std::string::npos) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_FALSE(fs::exists(out)) << args;
  }
}

}  // namespace
}  // namespace fa
