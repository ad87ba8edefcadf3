// No cracks: surfaces continuous in the depth map stay closed in the rendered view, while flow
// stays exact and agreement does not drop. "Thin hole": a fill pixel that a 3x3 morphological
// opening of the fill mask removes (a gap at most 2 px wide).
#include "flowanything/render/crack_closing.h"
#include "flowanything/render/fill_mask.h"

#include <gtest/gtest.h>

#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "flowanything/generator/pair_generator.h"
#include "flowanything/depth/scene_depth.h"
#include "flowanything/eval/agreement.h"
#include "flowanything/io/image_io.h"
#include "flowanything/models/network_models.h"
#include "flowanything/mpi/rgbd_mpi.h"
#include "flowanything/scene/demo_scene.h"
#include "flowanything/testing/test_data.h"

namespace fa {
namespace {

using testing::SameBits;

// Cracks: the uncovered pixels (FillReason::kUncovered: nothing, or too little, lands there). The
// fill mask also marks hidden and stretched pixels, often in thin strips along depth edges (small
// disocclusions), and grows every thin part by a pixel so that the filler never fills slivers:
// hole.png itself has no thin parts, and thin parts of what is uncovered are the cracks.
cv::Mat1b Uncovered(const Pair& p) { return p.fill_reasons == static_cast<uchar>(FillReason::kUncovered); }

cv::Mat1b ThinParts(const cv::Mat1b& mask) {
  cv::Mat1b h = mask != 0, opened;
  cv::morphologyEx(h, opened, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  return h & ~opened;
}

double ThinHoleFraction(const cv::Mat1b& hole) {
  return cv::countNonZero(ThinParts(hole)) / static_cast<double>(hole.total());
}

// Cracks proper: uncovered pixels in thin parts of the fill mask before its growth (every reason
// but kGrown), i.e. gaps at most 2 px wide with rendered content on both sides. Thin parts of the
// uncovered pixels alone (ThinHoleFraction(Uncovered)) also count uncovered slivers along thick
// hidden or stretched regions: a thick hole whose reason changes, not a crack.
double CrackFraction(const Pair& p) {
  const cv::Mat1b marked = (p.fill_reasons != static_cast<uchar>(FillReason::kFaithful)) &
                           (p.fill_reasons != static_cast<uchar>(FillReason::kGrown));
  return cv::countNonZero(ThinParts(marked) & Uncovered(p)) / static_cast<double>(marked.total());
}

// A far wall, a steep continuous ramp (1.5 plane steps per row) and a near floor.
struct Slanted {
  cv::Mat3b image;
  cv::Mat1f depth;
};
Slanted MakeSlanted(int w, int h) {
  Slanted s{MakeTexture(w, h, 21), cv::Mat1f(h, w)};
  for (int y = 0; y < h; ++y) {
    const double a = std::clamp((y - 90) / 40.0, 0.0, 1.0);
    for (int x = 0; x < w; ++x) s.depth(y, x) = static_cast<float>(1.0 / (0.05 + 0.95 * a));
  }
  return s;
}

// A random view: coverage 0, partial or 1 in blobs with 1-2 px cracks, colours and depths random.
TargetView RandomView(cv::RNG& rng, int w, int h, float colour_scale, float depth_lo, float depth_hi) {
  TargetView v{cv::Mat3f(h, w), cv::Mat1f(h, w), cv::Mat1f(h, w)};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double u = rng.uniform(0.0, 1.0);
      const float a = u < 0.12 ? 0.f : u < 0.2 ? static_cast<float>(rng.uniform(0.0, 0.6)) : 1.f;
      v.coverage(y, x) = a;
      for (int k = 0; k < 3; ++k) v.colour(y, x)[k] = a * colour_scale * static_cast<float>(rng.uniform(0.0, 255.0));
      v.depth(y, x) = a > 0 ? static_cast<float>(rng.uniform(depth_lo, depth_hi)) : 0.f;
    }
  return v;
}


TEST(Cracks, WindowSumsAtTheCracksEqualTheWholeImageBoxFilters) {
  cv::RNG rng(11);
  // Ordinary views (the direct sums), then ones whose values span too many binary orders for exact
  // double sums (the whole-image fallback): both must equal the whole-image formulation bit for bit.
  const struct {
    float colour_scale, depth_lo, depth_hi;
  } cases[] = {{1, 0.5f, 80}, {1, 1, 3}, {1e-9f, 0.5f, 80}, {1, 1e-6f, 1e6f}};
  int closed = 0;
  for (const auto& c : cases)
    for (int radius : {1, 2}) {
      for (int trial = 0; trial < 3; ++trial) {
        TargetView a = RandomView(rng, 97, 61, c.colour_scale, c.depth_lo, c.depth_hi);
        TargetView b{a.colour.clone(), a.coverage.clone(), a.depth.clone()};
        CrackClosingOptions o;
        o.radius = radius;
        o.max_disparity_gap = 0.5;
        const int na = CloseCracks(a, o), nb = CloseCracksWholeImage(b, o);
        EXPECT_EQ(na, nb);
        EXPECT_TRUE(SameBits(a.colour, b.colour));
        EXPECT_TRUE(SameBits(a.depth, b.depth));
        EXPECT_TRUE(SameBits(a.coverage, b.coverage));
        closed += na;
      }
    }
  EXPECT_GT(closed, 100);
}

TEST(Cracks, SlantedSurfaceStaysClosedAndFlowIsExactAndUnchanged) {
  constexpr int kW = 320, kH = 240;
  const Slanted s = MakeSlanted(kW, kH);
  const Intrinsics k = Intrinsics::FromHorizontalFov(kW, kH, 60);
  const SceneDepth sd = MakeSceneDepth(s.depth, DepthKind::kDepth, 1.0, "slanted");
  // Lateral motion: flow is linear in disparity, so the MPI's two-plane blend is exact.
  const Rigid3 m = Rigid3::FromEuler(0.0, 0.3, 0, 0, 0, 0);  // the ramp stretches 3x
  const ViewPair v = ViewPair::Same(k, kW, kH, m);
  RgbdMpiOptions plain, walls;
  walls.close_gap = 4;
  const Mpi a = BuildRgbdMpi(s.image, sd.disparity, sd.p_min, sd.p_max, plain);
  const Mpi b = BuildRgbdMpi(s.image, sd.disparity, sd.p_min, sd.p_max, walls);
  const TargetView ta = RenderTarget(a, v);
  TargetView tb = RenderTarget(b, v);
  CrackClosingOptions cc;
  cc.max_disparity_gap = 4 * (sd.p_max - sd.p_min) / 63;
  CloseCracks(tb, cc);
  const cv::Rect inner(4, 4, kW - 8, kH - 8);  // the band entering at the top is thick, not thin
  const double thin_before = ThinHoleFraction(cv::Mat1b(ta.coverage < 0.5)(inner));
  const double thin_after = ThinHoleFraction(cv::Mat1b(tb.coverage < 0.5)(inner));
  std::cout << "[ figure ] slanted surface thin holes: " << 100 * thin_before << " % without closing, " << 100 * thin_after
            << " % with\n";
  EXPECT_GT(thin_before, 0.01) << "the scene must crack without closing, or the test shows nothing";
  EXPECT_EQ(thin_after, 0.0);
  // Flow: identical with and without walls (they sit behind each pixel's opaque back plane), and exact.
  const SourceView fa = RenderSource(a, v), fb = RenderSource(b, v);
  EXPECT_EQ(cv::norm(fa.flow, fb.flow, cv::NORM_INF), 0.0);
  double worst = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      if (!fb.valid(y, x)) continue;
      const double z = s.depth(y, x);
      const cv::Vec3d X = m.Apply(k.KInv() * cv::Vec3d(x, y, 1) * z);
      worst = std::max({worst, std::abs(x + fb.flow(y, x)[0] - (k.fx * X[0] / X[2] + k.cx)),
                        std::abs(y + fb.flow(y, x)[1] - (k.fy * X[1] / X[2] + k.cy))});
    }
  EXPECT_LT(worst, 0.01) << "largest flow error in px";
  // The source view renders back exactly: walls are invisible from the source camera.
  const TargetView same = RenderTarget(b, ViewPair::Same(k, kW, kH, Rigid3::Identity()));
  EXPECT_GT(MaskedPsnr(TargetImage(same), s.image, cv::Mat1b(kH, kW, uchar(1))), 50.0);
}

TEST(Cracks, ThinHolesOnTheSharedPhotosWithTcMonoDepthBelowFiveHundredthsOfAPercent) {
  FA_REQUIRE_SHARED_DATA(data);
  const NetworkDepth model(std::shared_ptr<const InferenceEngine>(LoadEngine(data + "/models/tcmonodepth_tcsmallnet_192x320.onnx", 2)),
                           FindDepthPreset("tcmonodepth"));
  double thin_before = 0, thin_after = 0, agree_before = 0, agree_after = 0;
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(data + "/photos")) {
    const std::string path = e.path().string();
    if (!(path.ends_with(".png") || path.ends_with(".jpg"))) continue;
    const cv::Mat3b photo = ReadPhoto(path);
    const SceneDepth depth = model.Estimate(photo, path);
    const Intrinsics k = Intrinsics::FromHorizontalFov(photo.cols, photo.rows, 60);
    GeneratorOptions off, on;  // the default preset (driving), camera motion only
    off.close_gap = 0;
    off.crack_radius = 0;
    const ImageScene a(photo, depth, k, off), b(photo, depth, k, on);
    for (uint64_t seed : {1, 2}) {
      const Pair pa = a.Render(a.MotionFor(seed)), pb = b.Render(b.MotionFor(seed));
      thin_before += ThinHoleFraction(Uncovered(pa));
      thin_after += ThinHoleFraction(Uncovered(pb));
      EXPECT_EQ(ThinHoleFraction(pb.hole), 0.0) << path << ": hole.png has no thin parts";
      agree_before += AgreementPsnr(pa.img1, pa.img2, pa.flow, pa.valid, pa.occ);
      agree_after += AgreementPsnr(pb.img1, pb.img2, pb.flow, pb.valid, pb.occ);
      EXPECT_EQ(cv::norm(pa.flow, pb.flow, cv::NORM_INF), 0.0) << path << ": closing cracks must not change the flow";
      ++n;
    }
  }
  ASSERT_EQ(n, 16);
  thin_before /= n, thin_after /= n, agree_before /= n, agree_after /= n;
  std::cout << "[ figure ] thin holes (3x3 opening residue) on 8 photos x 2 motions, tcmonodepth: " << 100 * thin_before
            << " % without closing, " << 100 * thin_after << " % with; agreement " << agree_before << " -> " << agree_after
            << " dB\n";
  EXPECT_LT(thin_after, 0.0005);
  EXPECT_GT(thin_before, 0.002);
  // Agreement excludes points that land on filled pixels (occlusion): without closing, the cracks
  // are filled and their points left out, so it may read a little higher there.
  EXPECT_GE(agree_after, agree_before - 0.2);
}

// Moving objects proposed without masks (two per photo): their borders are depth or colour
// edges, so what they uncover is a fill region, not a crack.
TEST(Cracks, ThinHolesWithTwoProposedObjectsOnTheSharedPhotosBelowFiveHundredthsOfAPercent) {
  FA_REQUIRE_SHARED_DATA(data);
  const NetworkDepth model(std::shared_ptr<const InferenceEngine>(LoadEngine(data + "/models/tcmonodepth_tcsmallnet_192x320.onnx", 2)),
                           FindDepthPreset("tcmonodepth"));
  double thin = 0, cracks = 0;
  int n = 0, with_two = 0;
  for (const auto& e : std::filesystem::directory_iterator(data + "/photos")) {
    const std::string path = e.path().string();
    if (!(path.ends_with(".png") || path.ends_with(".jpg"))) continue;
    const cv::Mat3b photo = ReadPhoto(path);
    GeneratorOptions o;
    o.objects.pick.max_objects = 2;
    const ImageScene scene(photo, model.Estimate(photo, path), Intrinsics::FromHorizontalFov(photo.cols, photo.rows, 60), o);
    const Pair p = scene.Sample(7);
    const double t = ThinHoleFraction(Uncovered(p)), c = CrackFraction(p);
    EXPECT_EQ(ThinHoleFraction(p.hole), 0.0) << path << ": hole.png has no thin parts";
    std::cout << "[ figure ] " << e.path().filename().string() << ": " << p.segments.size() - 1 << " objects, thin holes "
              << 100 * t << " % (cracks " << 100 * c << " %), filled " << 100 * p.stats.hole_fraction << " %\n";
    thin += t;
    cracks += c;
    with_two += p.segments.size() == 3;
    ++n;
  }
  ASSERT_EQ(n, 8);
  std::cout << "[ figure ] thin holes with 2 proposed objects, 8 photos: " << 100 * thin / n << " % of thin uncovered "
            << "pixels, " << 100 * cracks / n << " % cracks (thin in the whole fill mask)\n";
  // Under 0.05 %, both the thin parts of the uncovered class and the cracks proper. Without the
  // objects' depth slabs (scene/object_depth.h) the uncovered class left 0.068 %: the far border
  // pixels of a moved object lagged behind it as specks over the region it vacated.
  EXPECT_LT(cracks / n, 0.0005);
  EXPECT_LT(thin / n, 0.0005);
  // 5 of 8: coffee.png and chelsea.png hold nothing whole within max_area (their only candidates are
  // pieces of the cup and saucer, of the table and of the cat, ObjectProposalOptions::
  // max_run_on_edge_share), camera.png holds one object.
  EXPECT_GE(with_two, 5);
}

}  // namespace
}  // namespace fa
