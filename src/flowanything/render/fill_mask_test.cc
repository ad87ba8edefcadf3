// The fill mask against closed-form geometry: a near rectangle before a far plane, moved sideways.
// Every target pixel is classified by projection (what it shows, and whether the source shows that
// point), and the generator's hole.png must mark the revealed and out-of-frame pixels and leave
// the covered ones, both where the depth step is a real edge (no walls) and where it is small
// enough for the MPI's close-gap walls to bridge it (the walls stretch it: rubber sheet).
#include "flowanything/render/fill_mask.h"

#include <gtest/gtest.h>

#include <cmath>

#include "flowanything/depth/scene_depth.h"
#include "flowanything/generator/pair_generator.h"
#include "flowanything/scene/demo_scene.h"

namespace fa {
namespace {

constexpr int kW = 320, kH = 240;

struct StepScene {
  cv::Mat1f depth;
  cv::Rect near_rect;
  double z_far, z_near;
};

// Far plane z_far, a rectangle at z_near; with `corner`, a small patch at z = 1 in the lower left
// corner that widens the disparity range so that the rectangle's step spans few plane steps.
StepScene MakeStep(double z_far, double z_near, bool corner) {
  StepScene s{cv::Mat1f(kH, kW, static_cast<float>(z_far)), cv::Rect(110, 70, 100, 100), z_far, z_near};
  s.depth(s.near_rect).setTo(static_cast<float>(z_near));
  if (corner) s.depth(cv::Rect(0, kH - 16, 16, 16)).setTo(1.f);
  return s;
}

enum Truth { kCovered, kRevealed, kOutside, kSkip };

// What target pixel (x, y) shows under X_t = X_s + t: the near rectangle if its back-projection at
// z_near lands in it, else the far plane; revealed if the source sees the rectangle at that far
// point's position, out of frame if the position is outside the image. Pixels within 1.5 px of an
// edge of the moved rectangle, or near the corner patch, are skipped (their colour is a blend).
Truth Classify(const StepScene& s, const Intrinsics& k, const cv::Vec3d& t, int x, int y) {
  auto back = [&](double z) {  // source position of target (x, y) on the plane at depth z
    const cv::Vec3d X = k.KInv() * cv::Vec3d(x, y, 1) * (z + t[2]) - t;
    return cv::Vec2d(k.fx * X[0] / X[2] + k.cx, k.fy * X[1] / X[2] + k.cy);
  };
  const cv::Rect2d r(s.near_rect.x - 0.5, s.near_rect.y - 0.5, s.near_rect.width, s.near_rect.height);
  const cv::Vec2d n = back(s.z_near), f = back(s.z_far);
  auto inside_by = [](const cv::Rect2d& b, const cv::Vec2d& p, double m) {
    return p[0] > b.x + m && p[1] > b.y + m && p[0] < b.x + b.width - m && p[1] < b.y + b.height - m;
  };
  if (inside_by(r, n, -1.5) && !inside_by(r, n, 1.5)) return kSkip;
  if (inside_by(r, n, 0)) return kCovered;
  if (f[0] < 24 && f[1] > kH - 40) return kSkip;  // the corner patch and what it hides
  if (!(f[0] > -0.5 && f[1] > -0.5 && f[0] < kW - 0.5 && f[1] < kH - 0.5)) return kOutside;
  if (inside_by(r, f, -1.5) && !inside_by(r, f, 1.5)) return kSkip;
  return inside_by(r, f, 0) ? kRevealed : kCovered;
}

struct Scores {
  double revealed_recall, outside_recall, covered_marked;
  long revealed, outside, covered;
};

Scores Score(const StepScene& s, const cv::Vec3d& t) {
  const Intrinsics k = Intrinsics::FromHorizontalFov(kW, kH, 60);
  GeneratorOptions o;
  o.motion = Rigid3{cv::Matx33d::eye(), t};
  const ImageScene scene(MakeTexture(kW, kH, 3), MakeSceneDepth(s.depth, DepthKind::kDepth, 1.0, "step"), k, o);
  const Pair p = scene.Render(*o.motion);
  long n[3] = {0, 0, 0}, marked[3] = {0, 0, 0};
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const Truth c = Classify(s, k, t, x, y);
      if (c == kSkip) continue;
      ++n[c];
      marked[c] += p.hole(y, x) != 0;
    }
  return {marked[kRevealed] / double(n[kRevealed]), marked[kOutside] / double(n[kOutside]), marked[kCovered] / double(n[kCovered]),
          n[kRevealed], n[kOutside], n[kCovered]};
}

TEST(FillMask, MarksRevealedAndOutOfFramePixelsBehindARealDepthEdge) {
  const Scores s = Score(MakeStep(4.0, 2.0, false), {0.12, 0.03, 0});
  std::cout << "[ figure ] real edge: revealed " << s.revealed << " px, recall " << s.revealed_recall << "; out of frame "
            << s.outside << " px, recall " << s.outside_recall << "; covered " << s.covered << " px, marked "
            << 100 * s.covered_marked << " %\n";
  ASSERT_GT(s.revealed, 300);
  ASSERT_GT(s.outside, 300);
  EXPECT_GE(s.revealed_recall, 0.97);
  EXPECT_GE(s.outside_recall, 0.97);
  EXPECT_LE(s.covered_marked, 0.01);
}

// The step (3.7 plane steps of the range the corner patch sets) is within close_gap: the MPI
// walls bridge it and the view stretches the rectangle's border over the revealed strip. Those
// pixels are not what the photo shows, so they are marked too.
TEST(FillMask, MarksTheStripAWallStretchesOverASmallDepthStep) {
  const StepScene step = MakeStep(4.0, 3.4, true);
  const Scores s = Score(step, {0.5, 0, 0});
  std::cout << "[ figure ] bridged step: revealed " << s.revealed << " px, recall " << s.revealed_recall << "; covered "
            << s.covered << " px, marked " << 100 * s.covered_marked << " %\n";
  ASSERT_GT(s.revealed, 150);
  EXPECT_GE(s.revealed_recall, 0.9);
  EXPECT_LE(s.covered_marked, 0.02);
}

TEST(FillMask, StretchedPixelsFollowTheMagnificationOfTheMapping) {
  // Source positions of a linear mapping x_s = A x_t: magnification 1 / (A's smaller singular value).
  auto stretched_share = [](const cv::Matx22d& a, double bound) {
    cv::Mat2f xs(40, 50);
    for (int y = 0; y < xs.rows; ++y)
      for (int x = 0; x < xs.cols; ++x) {
        const cv::Vec2d p = a * cv::Vec2d(x, y);
        xs(y, x) = cv::Vec2f(static_cast<float>(p[0] + 3), static_cast<float>(p[1] + 2));
      }
    return cv::countNonZero(StretchedPixels(xs, cv::Mat1b(), bound)) / double(xs.total());
  };
  EXPECT_EQ(stretched_share({1, 0, 0, 1}, 2.0), 0.0);
  EXPECT_EQ(stretched_share({0.6, 0, 0, 1}, 2.0), 0.0);  // magnification 1.67
  EXPECT_EQ(stretched_share({0.4, 0, 0, 1}, 2.0), 1.0);  // 2.5 in x
  EXPECT_EQ(stretched_share({1, 0, 0, 0.4}, 2.0), 1.0);  // 2.5 in y
  const double c = std::cos(0.7), s = std::sin(0.7);
  EXPECT_EQ(stretched_share(cv::Matx22d(c, -s, s, c) * cv::Matx22d(0.45, 0, 0, 3), 2.0), 1.0);  // rotated: 2.2
  EXPECT_EQ(stretched_share(cv::Matx22d(c, -s, s, c) * cv::Matx22d(0.55, 0, 0, 3), 2.0), 0.0);  // rotated: 1.8
  EXPECT_EQ(stretched_share({0.4, 0, 0, 1}, 3.0), 0.0);
  // A group boundary: no differences across it, so a jump there is no stretch.
  cv::Mat2f xs(10, 10);
  cv::Mat1b groups(10, 10, uchar(0));
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) {
      xs(y, x) = cv::Vec2f(static_cast<float>(x < 5 ? x : x + 50), static_cast<float>(y));
      groups(y, x) = x < 5;
    }
  EXPECT_EQ(cv::countNonZero(StretchedPixels(xs, groups, 2.0)), 0);
}

}  // namespace
}  // namespace fa
