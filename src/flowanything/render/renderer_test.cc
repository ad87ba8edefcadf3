// Exact geometry: flow and occlusion of planar scenes against closed-form homographies.
#include "flowanything/render/renderer.h"

#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "flowanything/depth/scene_depth.h"
#include "flowanything/eval/agreement.h"
#include "flowanything/mpi/rgbd_mpi.h"
#include "flowanything/scene/demo_scene.h"
#include "flowanything/testing/test_data.h"

namespace fa {
namespace {

using testing::SameBits;

constexpr int kW = 320, kH = 240;

// Where the point seen at source pixel (x, y) at depth z lands in the target, by projection.
cv::Vec2d Project(const Intrinsics& k, const Rigid3& m, double x, double y, double z) {
  const cv::Vec3d X = k.KInv() * cv::Vec3d(x, y, 1) * z;
  const cv::Vec3d Xt = m.Apply(X);
  return {k.fx * Xt[0] / Xt[2] + k.cx, k.fy * Xt[1] / Xt[2] + k.cy};
}

struct Rendered {
  SourceView source;
  TargetView target;
  cv::Mat1b occ;
};

Rendered RenderScene(const cv::Mat3b& image, const cv::Mat1f& depth, const Intrinsics& k, const Rigid3& m) {
  const SceneDepth sd = MakeSceneDepth(depth, DepthKind::kDepth, 1.0, "test");
  RgbdMpiOptions o;
  o.background_band = BackgroundBandFor(k.fx, cv::norm(m.t), sd.p_min, sd.p_max, kW, kH);
  const Mpi mpi = BuildRgbdMpi(image, sd.disparity, sd.p_min, sd.p_max, o);
  const ViewPair v = ViewPair::Same(k, kW, kH, m);
  Rendered r{RenderSource(mpi, v), RenderTarget(mpi, v), {}};
  r.occ = OcclusionMask(r.source, r.target, 1.5 * (sd.p_max - sd.p_min) / 63);
  return r;
}

class PlaneFlow : public ::testing::TestWithParam<std::array<double, 6>> {};

TEST_P(PlaneFlow, EqualsPlaneHomographyOnEveryValidPixel) {
  const auto p = GetParam();
  const Rigid3 m = Rigid3::FromEuler(p[0], p[1], p[2], p[3], p[4], p[5]);
  const Intrinsics k = Intrinsics::FromHorizontalFov(kW, kH, 60);
  const double z = 3.0;
  const Rendered r = RenderScene(MakeTexture(kW, kH, 7), cv::Mat1f(kH, kW, static_cast<float>(z)), k, m);
  double worst = 0;
  int valid = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      if (!r.source.valid(y, x)) continue;
      ++valid;
      const cv::Vec2d t = Project(k, m, x, y, z);
      worst = std::max({worst, std::abs(x + r.source.flow(y, x)[0] - t[0]), std::abs(y + r.source.flow(y, x)[1] - t[1])});
    }
  EXPECT_EQ(valid, kW * kH);
  EXPECT_LT(worst, 0.01) << "largest flow error in px";
}

INSTANTIATE_TEST_SUITE_P(
    TranslationsAndSingleAxisRotations, PlaneFlow,
    ::testing::Values(std::array<double, 6>{0.3, 0, 0, 0, 0, 0}, std::array<double, 6>{0, -0.25, 0, 0, 0, 0},
                      std::array<double, 6>{0, 0, 0.5, 0, 0, 0}, std::array<double, 6>{0, 0, -0.6, 0, 0, 0},
                      std::array<double, 6>{0.1, 0.2, 0.3, 0, 0, 0}, std::array<double, 6>{0, 0, 0, 0.05, 0, 0},
                      std::array<double, 6>{0, 0, 0, 0, -0.08, 0}, std::array<double, 6>{0, 0, 0, 0, 0, 0.1}));

TEST(PlaneFlow, RelativeDepthMapsToTheSameGeometry) {
  // A constant relative inverse depth sits on the nearest plane (z = 1): flow is that plane's.
  const Intrinsics k = Intrinsics::FromHorizontalFov(kW, kH, 60);
  const Rigid3 m = Rigid3::FromEuler(0.05, 0.02, 0.1, 0, 0.01, 0);
  const SceneDepth sd = MakeSceneDepth(cv::Mat1f(kH, kW, 0.5f), DepthKind::kInverse, 1.0, "test");
  const Mpi mpi = BuildRgbdMpi(MakeTexture(kW, kH, 3), sd.disparity, sd.p_min, sd.p_max, {});
  const SourceView s = RenderSource(mpi, ViewPair::Same(k, kW, kH, m));
  const cv::Vec2d t = Project(k, m, 100, 50, 1.0);
  EXPECT_NEAR(100 + s.flow(50, 100)[0], t[0], 1e-3);
  EXPECT_NEAR(50 + s.flow(50, 100)[1], t[1], 1e-3);
}

// Views one pixel wide or high: each point sees itself (nothing occluded), one moved by a pixel
// along the view leaves it (occluded), and no quad reads past the tables (the sanitizer build).
TEST(Occlusion, ViewsOnePixelWideOrHigh) {
  for (const cv::Size size : {cv::Size(1, 5), cv::Size(5, 1), cv::Size(1, 1)}) {
    SourceView s{cv::Mat2f(size, cv::Vec2f(0, 0)), cv::Mat1f(size, 2.f), cv::Mat1f(size, 1.f), cv::Mat1b(size, uchar(1))};
    const TargetView t{cv::Mat3f(size, cv::Vec3f(0, 0, 0)), cv::Mat1f(size, 1.f), cv::Mat1f(size, 2.f)};
    EXPECT_EQ(cv::countNonZero(OcclusionMask(s, t, 0.01)), 0) << size;
    s.flow.setTo(cv::Vec2f(size.width > 1 ? 1.f : 0.f, size.height > 1 ? 1.f : 0.f));
    if (size.area() > 1) {
      EXPECT_EQ(cv::countNonZero(OcclusionMask(s, t, 0.01)), 1) << size << ": the last point leaves the view";
    }
  }
}

TEST(TwoPlanes, OcclusionMaskEqualsTheAnalyticOne) {
  const Intrinsics k = Intrinsics::FromHorizontalFov(kW, kH, 60);
  const double z_near = 2.0, z_far = 8.0;
  const cv::Rect box(110, 70, 90, 80);
  cv::Mat1f depth(kH, kW, static_cast<float>(z_far));
  depth(box).setTo(z_near);
  cv::Mat3b image = MakeTexture(kW, kH, 11);
  MakeTexture(kW, kH, 12)(box).copyTo(image(box));
  for (const Rigid3& m : {Rigid3::FromEuler(0.35, 0, 0, 0, 0, 0), Rigid3::FromEuler(-0.2, 0.15, 0.1, 0, 0, 0),
                          Rigid3::FromEuler(0.1, -0.3, -0.2, 0.01, 0.02, -0.03)}) {
    const Rendered r = RenderScene(image, depth, k, m);
    // The near box's footprint in the target: project its corners (a plane maps quads to quads).
    std::vector<cv::Point2f> quad;
    for (const cv::Point2d c : {cv::Point2d(box.x - 0.5, box.y - 0.5), cv::Point2d(box.br().x - 0.5, box.y - 0.5),
                                cv::Point2d(box.br().x - 0.5, box.br().y - 0.5), cv::Point2d(box.x - 0.5, box.br().y - 0.5)}) {
      const cv::Vec2d t = Project(k, m, c.x, c.y, z_near);
      quad.emplace_back(static_cast<float>(t[0]), static_cast<float>(t[1]));
    }
    int checked = 0, wrong = 0, occluded = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const bool near = box.contains({x, y});
        const cv::Vec2d t = Project(k, m, x, y, near ? z_near : z_far);
        const bool out = t[0] < 0 || t[1] < 0 || t[0] > kW - 1 || t[1] > kH - 1;
        const double inside = cv::pointPolygonTest(quad, cv::Point2f(static_cast<float>(t[0]), static_cast<float>(t[1])), true);
        // Within 2 px of the footprint's edge the answer depends on sub-pixel blending (1 px of
        // bilinear edge in the rendered target, 1 px of bilinear lookup); everywhere else it is decided.
        const double to_frame = std::min({t[0], t[1], kW - 1 - t[0], kH - 1 - t[1]});
        if (std::abs(inside) < 2.0 || std::abs(to_frame) < 1e-3) continue;
        const bool expect = out || (!near && inside > 0);
        ++checked;
        occluded += expect;
        if ((r.occ(y, x) != 0) != expect && wrong < 8)
          ADD_FAILURE() << x << "," << y << " near=" << near << " expect=" << expect << " inside=" << inside << " t=" << t[0] << "," << t[1];
        wrong += (r.occ(y, x) != 0) != expect;
      }
    EXPECT_GT(occluded, 500);
    EXPECT_EQ(wrong, 0) << "of " << checked << " decided pixels";
  }
}

TEST(TwoPlanes, TargetDepthAndFlowPerSurface) {
  const Intrinsics k = Intrinsics::FromHorizontalFov(kW, kH, 60);
  const cv::Rect box(110, 70, 90, 80);
  cv::Mat1f depth(kH, kW, 8.f);
  depth(box).setTo(2.f);
  const Rigid3 m = Rigid3::FromEuler(0.3, 0.1, 0.2, 0, 0, 0);
  const Rendered r = RenderScene(MakeTexture(kW, kH, 5), depth, k, m);
  // Interior pixels of each surface: flow of its own plane, target depth z + tz.
  for (const cv::Point p : {cv::Point(150, 100), cv::Point(30, 200), cv::Point(290, 30)}) {
    const double z = box.contains(p) ? 2.0 : 8.0;
    const cv::Vec2d t = Project(k, m, p.x, p.y, z);
    EXPECT_NEAR(p.x + r.source.flow(p)[0], t[0], 0.01);
    EXPECT_NEAR(p.y + r.source.flow(p)[1], t[1], 0.01);
    EXPECT_NEAR(r.source.target_depth(p), z + 0.2, 1e-4);
  }
}

TEST(SourceView, RendersTheSourceImageBack) {
  // The identity motion reproduces I_s exactly: the built-in MPI is exact in the source view.
  const Intrinsics k = Intrinsics::FromHorizontalFov(kW, kH, 60);
  const DemoScene demo = MakeDemoScene(kW, kH);
  const SceneDepth sd = MakeSceneDepth(demo.depth, DepthKind::kDepth, 1.0, "demo");
  RgbdMpiOptions o;
  o.background_band = 20;
  const Mpi mpi = BuildRgbdMpi(demo.image, sd.disparity, sd.p_min, sd.p_max, o);
  const TargetView t = RenderTarget(mpi, ViewPair::Same(k, kW, kH, Rigid3::Identity()));
  const cv::Mat3b img = TargetImage(t);
  EXPECT_EQ(cv::norm(img, demo.image, cv::NORM_INF), 0);
  double cov_min, cov_max;
  cv::minMaxLoc(t.coverage, &cov_min, &cov_max);
  EXPECT_NEAR(cov_min, 1.0, 1e-5);
  // Expected disparity equals the pixel's own (weights linear in disparity).
  for (const cv::Point p : {cv::Point(10, 230), cv::Point(160, 120), cv::Point(300, 20)})
    EXPECT_NEAR(1.0 / t.depth(p), sd.disparity(p), 2e-3 * sd.disparity(p));
}


// An MPI of the demo scene, and one of a slanted ground (smooth depth: each plane a thin band).
std::vector<Mpi> TestMpis() {
  const DemoScene demo = MakeDemoScene(kW, kH);
  const SceneDepth sd = MakeSceneDepth(demo.depth, DepthKind::kDepth, 1.0, "demo");
  cv::Mat1f ground(kH, kW);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) ground(y, x) = 2.f + 30.f * (kH - y) / kH + 0.01f * x;
  const SceneDepth gd = MakeSceneDepth(ground, DepthKind::kDepth, 1.0, "ground");
  RgbdMpiOptions o;
  o.close_gap = 4;
  return {BuildRgbdMpi(demo.image, sd.disparity, sd.p_min, sd.p_max, o),
          BuildRgbdMpi(demo.image, gd.disparity, gd.p_min, gd.p_max, o)};
}

TEST(Occupancy, MayHoldIsFalseOnlyWhereNoSampleIsOpaque) {
  cv::RNG rng(3);
  for (const Mpi& mpi : TestMpis()) {
    int skipped = 0, tested = 0;
    for (size_t n = 0; n < mpi.planes.size(); n += 3) {
      const MpiPlane& p = mpi.planes[n];
      ASSERT_FALSE(p.occupancy.empty());
      for (int k = 0; k < 200; ++k) {
        const int x0 = rng.uniform(-10, kW + 5), y0 = rng.uniform(-10, kH + 5);
        const int x1 = x0 + rng.uniform(0, 40), y1 = y0 + rng.uniform(0, 40);
        bool any = false;
        for (int y = std::max(0, y0); y <= std::min(kH - 1, y1) && !any; ++y)
          for (int x = std::max(0, x0); x <= std::min(kW - 1, x1) && !any; ++x) {
            const Rgba* s = p.At(x, y);
            any = s && (*s)[3] > 0;
          }
        ++tested;
        if (!p.MayHold(x0, y0, x1, y1)) {
          ++skipped;
          EXPECT_FALSE(any) << "plane " << n << " box " << x0 << "," << y0 << " " << x1 << "," << y1;
        }
      }
    }
    EXPECT_GT(skipped, tested / 4) << "the index rules out most small boxes of a plane";
  }
}

// The per-pixel bits (made while the samples are set) against the samples themselves, and the 2x2
// and box tests against their definitions on every quad of the plane and on random boxes, borders
// and the rows beyond included.
TEST(Occupancy, BitsAreTheSamplesWithOpacity) {
  std::vector<Mpi> mpis = TestMpis();
  {  // and a network MPI: opacity from densities, some of it zero
    cv::RNG rng(5);
    std::vector<cv::Mat> colour, density;
    for (int n = 0; n < 6; ++n) {
      cv::Mat3f c(kH, kW);
      cv::Mat1f d(kH, kW);
      rng.fill(c, cv::RNG::UNIFORM, 0, 255);
      rng.fill(d, cv::RNG::UNIFORM, -2, 2);  // negative: transparent
      colour.push_back(c), density.push_back(d);
    }
    mpis.push_back(MpiFromDensity(colour, density, PlaneDepthsUniformInDisparity(6, 0.1, 1.0)));
  }
  for (const Mpi& mpi : mpis) {
    int set = 0, held = 0, boxes = 0;
    for (size_t n = 0; n < mpi.planes.size(); ++n) {
      const MpiPlane& p = mpi.planes[n];
      auto opaque = [&](int x, int y) {
        if (x < 0 || y < 0 || x >= kW || y >= kH) return false;
        const Rgba* s = p.At(x, y);
        return s && (*s)[3] > 0;
      };
      for (int y = -1; y <= kH; ++y)
        for (int x = -1; x <= kW; ++x) {
          const uint64_t word = p.opaque[static_cast<size_t>(y + 1) * p.opaque_stride + ((x + 1) >> 6)];
          const bool bit = (word >> ((x + 1) & 63)) & 1;
          ASSERT_EQ(bit, opaque(x, y)) << "plane " << n << " at " << x << "," << y;
          set += bit;
        }
      for (int y = -1; y < kH; ++y)
        for (int x = -1; x < kW; ++x)
          ASSERT_EQ(p.MayHold2x2(x, y), opaque(x, y) || opaque(x + 1, y) || opaque(x, y + 1) || opaque(x + 1, y + 1))
              << "plane " << n << " quad " << x << "," << y;
      // AnyOpaque against its definition on boxes of 1 to 4 rows and up to 150 columns, at every
      // offset to the 64-bit words, padding included.
      cv::RNG rng(static_cast<uint64_t>(n) + 1);
      for (int t = 0; t < 3000; ++t, ++boxes) {
        const int x0 = rng.uniform(-1, kW + 1), y0 = rng.uniform(-1, kH + 1);
        const int x1 = std::min(kW, x0 + rng.uniform(0, 150)), y1 = std::min(kH, y0 + rng.uniform(0, 4));
        bool any = false;
        for (int y = y0; y <= y1 && !any; ++y)
          for (int x = x0; x <= x1 && !any; ++x) any = opaque(x, y);
        ASSERT_EQ(p.AnyOpaque(x0, y0, x1, y1), any) << "plane " << n << " box " << x0 << "," << y0 << " " << x1 << "," << y1;
        held += any;
      }
    }
    EXPECT_GT(set, kW * kH / 2) << "the MPI holds something";
    EXPECT_GT(held, 0) << "boxes with opacity";
    EXPECT_LT(held, boxes) << "boxes without";
  }
}

TEST(Occupancy, TheIndexChangesNoRenderedBit) {
  const Intrinsics k = Intrinsics::FromHorizontalFov(kW, kH, 60);
  const Rigid3 motions[] = {Rigid3::FromEuler(0.3, -0.1, 0.6, 0.01, -0.02, 0.01),
                            Rigid3::FromEuler(-1.5, 0.4, -2.0, 0.05, 0.1, -0.08),
                            Rigid3::FromEuler(0, 0, 3.0, 0, 0, 0.3)};
  for (const Mpi& indexed : TestMpis()) {
    Mpi plain = indexed;
    for (MpiPlane& p : plain.planes) p.occupancy.clear(), p.opaque.clear();
    for (const Rigid3& m : motions) {
      const ViewPair views = ViewPair::Same(k, kW, kH, m);
      const TargetView a = RenderTarget(indexed, views), b = RenderTarget(plain, views);
      EXPECT_TRUE(SameBits(a.colour, b.colour));
      EXPECT_TRUE(SameBits(a.coverage, b.coverage));
      EXPECT_TRUE(SameBits(a.depth, b.depth));
      EXPECT_GT(cv::countNonZero(a.coverage > 0.5), kW * kH / 4);
    }
  }
}

}  // namespace
}  // namespace fa
