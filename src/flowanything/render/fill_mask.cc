#include "flowanything/render/fill_mask.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"

namespace fa {

void FillMaskOptions::Check() const {
  if (!(min_coverage > 0 && min_coverage <= 1)) throw Error("fill mask: min_coverage must be in (0, 1]");
  if (!(max_magnification > 1)) throw Error("fill mask: max_magnification must be > 1");
  if (!(hidden_tolerance >= 0)) throw Error("fill mask: hidden_tolerance must be >= 0");
}

namespace {

// Back from the target camera to the source one, for content at target-camera depth z (what the
// renderer's depth holds): X_s = R^T (z K_t^-1 x - t) = z (q0 + x q1) - R^T t on row y, with
// q0 = R^T K_t^-1 (0, y, 1) and q1 = R^T K_t^-1 (1, 0, 0); projected by K_s, source depth X_s.z.
struct BackProjection {
  cv::Matx33d rt_kinv;  // R^T K_t^-1
  cv::Vec3f rt_t, q1;
  BackProjection(const Rigid3& m, const Intrinsics& target)
      : rt_kinv(m.R.t() * target.KInv()), rt_t(m.R.t() * m.t), q1(rt_kinv(0, 0), rt_kinv(1, 0), rt_kinv(2, 0)) {}
  cv::Vec3f RowBase(int y) const {
    const cv::Vec3d q = rt_kinv * cv::Vec3d(0, y, 1);
    return cv::Vec3f(static_cast<float>(q[0]), static_cast<float>(q[1]), static_cast<float>(q[2]));
  }
};

}  // namespace

cv::Mat1b FillReasons(const FillMaskInput& in, const FillMaskOptions& o) {
  o.Check();
  const TargetView& v = in.view;
  const int w = v.coverage.cols, h = v.coverage.rows;
  const int sw = in.source_disparity.cols, sh = in.source_disparity.rows;
  if (in.motions.empty()) throw Error("fill mask: no segment motions");
  if (!in.front.empty() && in.front.size() != v.coverage.size()) throw Error("fill mask: front segments differ in size");
  if (!in.front.empty()) {
    double lo, hi;
    cv::minMaxLoc(in.front, &lo, &hi);
    if (hi >= static_cast<double>(in.motions.size())) throw Error("fill mask: a front segment without a motion");
  }
  std::vector<BackProjection> back;
  for (const Rigid3& m : in.motions) back.emplace_back(m, in.target);
  const int segments = static_cast<int>(back.size());
  cv::Mat1b reason(h, w);
  cv::Mat2f xs(h, w);  // source position of each covered, in-frame pixel; NaN elsewhere
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float fx = static_cast<float>(in.source.fx), fy = static_cast<float>(in.source.fy);
  const float cx = static_cast<float>(in.source.cx), cy = static_cast<float>(in.source.cy);
  const float min_cov = o.min_coverage, tol = static_cast<float>(o.hidden_tolerance);
  const float hi_u = sw - 0.5f, hi_v = sh - 0.5f;
  constexpr float kSome = 1.f / 16;  // a bilinear tap with less weight than this does not count
  constexpr uchar kFaithful = static_cast<uchar>(FillReason::kFaithful), kUncovered = static_cast<uchar>(FillReason::kUncovered),
                  kOutOfFrame = static_cast<uchar>(FillReason::kOutOfFrame), kHidden = static_cast<uchar>(FillReason::kHidden);
  ParallelFor(h, 16, [&](int row_begin, int row_end) {  // y0, y1 below are a tap's rows
    std::vector<cv::Vec3f> base(segments);
    for (int y = row_begin; y < row_end; ++y) {
      for (int k = 0; k < segments; ++k) base[k] = back[k].RowBase(y);
      const float* cov = v.coverage[y];
      const float* dep = v.depth[y];
      const uchar* fr = in.front.empty() ? nullptr : in.front[y];
      uchar* r = reason[y];
      cv::Vec2f* s = xs[y];
      for (int x = 0; x < w; ++x) {
        s[x] = {nan, nan};
        const float d = dep[x];
        if (!(cov[x] >= min_cov) || !(d > 0)) {
          r[x] = kUncovered;
          continue;
        }
        const int k = fr ? fr[x] : 0;
        const BackProjection& b = back[k];
        const float X = d * (base[k][0] + x * b.q1[0]) - b.rt_t[0], Y = d * (base[k][1] + x * b.q1[1]) - b.rt_t[1],
                    Z = d * (base[k][2] + x * b.q1[2]) - b.rt_t[2];
        const float iz = 1.f / Z;
        const float u = fx * X * iz + cx, t = fy * Y * iz + cy;
        if (!(Z > 1e-9f) || !(u > -0.5f && t > -0.5f && u < hi_u && t < hi_v)) {
          r[x] = kOutOfFrame;
          continue;
        }
        s[x] = {u, t};
        // The nearest surface (largest disparity) among the bilinear taps at (u, t) with weight.
        // floor (u, t > -0.5 here, so truncation of u + 1 is floor + 1)
        const int x0 = std::max(0, static_cast<int>(u + 1.f) - 1), y0 = std::max(0, static_cast<int>(t + 1.f) - 1);
        const int x1 = std::min(x0 + 1, sw - 1), y1 = std::min(y0 + 1, sh - 1);
        const float au = std::clamp(u - x0, 0.f, 1.f), at = std::clamp(t - y0, 0.f, 1.f);
        const float* p0 = in.source_disparity[y0];
        const float* p1 = in.source_disparity[y1];
        const float p = std::max(std::max((1 - au) * (1 - at) >= kSome ? p0[x0] : 0.f, au * (1 - at) >= kSome ? p0[x1] : 0.f),
                                 std::max((1 - au) * at >= kSome ? p1[x0] : 0.f, au * at >= kSome ? p1[x1] : 0.f));
        r[x] = p > iz + tol ? kHidden : kFaithful;
      }
    }
  });
  reason.setTo(static_cast<uchar>(FillReason::kStretched),
               (reason == static_cast<uchar>(FillReason::kFaithful)) & StretchedPixels(xs, in.front, o.max_magnification));
  if (o.grow_thin) {
    const cv::Mat1b marked = reason != 0;
    cv::Mat1b opened, grown;
    const cv::Mat k3 = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
    cv::morphologyEx(marked, opened, cv::MORPH_OPEN, k3);
    cv::dilate(marked & ~opened, grown, k3);
    reason.setTo(static_cast<uchar>(FillReason::kGrown), grown & ~marked);
  }
  return reason;
}

cv::Mat1b StretchedPixels(const cv::Mat2f& xs, const cv::Mat1b& groups, double max_magnification) {
  const int w = xs.cols, h = xs.rows;
  if (!groups.empty() && groups.size() != xs.size()) throw Error("stretch test: groups differ in size");
  cv::Mat1b out(h, w, uchar(0));
  const double min_sigma2 = 1.0 / (max_magnification * max_magnification);
  ParallelFor(h, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const cv::Vec2f* row = xs[y];
      const cv::Vec2f* up = y > 0 ? xs[y - 1] : nullptr;
      const cv::Vec2f* down = y + 1 < h ? xs[y + 1] : nullptr;
      const uchar* g = groups.empty() ? nullptr : groups[y];
      const uchar* gu = groups.empty() || !up ? nullptr : groups[y - 1];
      const uchar* gd = groups.empty() || !down ? nullptr : groups[y + 1];
      uchar* o = out[y];
      for (int x = 0; x < w; ++x) {
        if (std::isnan(row[x][0])) continue;
        const int gx = g ? g[x] : 0;
        // A neighbour counts when it has a position and the same group.
        const bool l = x > 0 && !std::isnan(row[x - 1][0]) && (!g || g[x - 1] == gx);
        const bool r = x + 1 < w && !std::isnan(row[x + 1][0]) && (!g || g[x + 1] == gx);
        const bool u = up && !std::isnan(up[x][0]) && (!gu || gu[x] == gx);
        const bool d = down && !std::isnan(down[x][0]) && (!gd || gd[x] == gx);
        if (!(l || r) || !(u || d)) continue;
        // Central differences, one-sided at an end.
        const cv::Vec2f jx = l && r ? (row[x + 1] - row[x - 1]) * 0.5f : r ? row[x + 1] - row[x] : row[x] - row[x - 1];
        const cv::Vec2f jy = u && d ? (down[x] - up[x]) * 0.5f : d ? down[x] - row[x] : row[x] - up[x];
        // The smaller singular value of J = [jx jy]: sigma^2 = (s - sqrt(s^2 - 4 det^2)) / 2.
        const double s = static_cast<double>(jx.dot(jx)) + jy.dot(jy);
        const double det = static_cast<double>(jx[0]) * jy[1] - static_cast<double>(jx[1]) * jy[0];
        const double sigma2 = 0.5 * (s - std::sqrt(std::max(0.0, s * s - 4 * det * det)));
        o[x] = sigma2 < min_sigma2;
      }
    }
  });
  return out;
}

cv::Mat1b FillMask(const cv::Mat1b& reasons) {
  cv::Mat1b m = reasons != 0;
  return m / 255;
}

}  // namespace fa
