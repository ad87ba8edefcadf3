#include "flowanything/render/frame_mask.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace fa {

cv::Mat1f FarthestNearbyDepth(const cv::Mat1f& depth) {
  constexpr int kCell = 4;
  const int cw = (depth.cols + kCell - 1) / kCell, ch = (depth.rows + kCell - 1) / kCell;
  cv::Mat1f grid(ch, cw, 0.f);
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x) grid(y / kCell, x / kCell) = std::max(grid(y / kCell, x / kCell), depth(y, x));
  // Grow the rendered cells into the empty ones, one 3x3 ring at a time, each taking the farthest.
  for (int ring = 0; ring < cw + ch && cv::countNonZero(grid) < static_cast<int>(grid.total()); ++ring) {
    if (cv::countNonZero(grid) == 0) break;
    cv::Mat1f grown;
    cv::dilate(grid, grown, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
    grown.copyTo(grid, grid == 0);
  }
  cv::Mat1f out(depth.size());
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x) out(y, x) = depth(y, x) > 0 ? depth(y, x) : grid(y / kCell, x / kCell);
  return out;
}

cv::Mat1b OutOfFrameFill(const ViewPair& views, const cv::Mat1b& fill, const cv::Mat1f& depth, int sw, int sh) {
  cv::Mat1b out(fill.size(), uchar(0));
  if (cv::countNonZero(fill) == 0) return out;
  const cv::Mat1f guide = FarthestNearbyDepth(depth);
  // Target pixel at target depth z -> source: X_s = R^T (z K_t^-1 x_t - t).
  const cv::Matx33d kt_inv = views.target.KInv(), ks = views.source.K(), rt = views.motion.R.t();
  for (int y = 0; y < fill.rows; ++y)
    for (int x = 0; x < fill.cols; ++x) {
      if (!fill(y, x)) continue;
      const double z = guide(y, x);
      if (!(z > 0)) {
        out(y, x) = 1;
        continue;
      }
      const cv::Vec3d ray = kt_inv * cv::Vec3d(x, y, 1);
      const cv::Vec3d s = ks * (rt * (ray * (z / ray[2]) - views.motion.t));
      if (!(s[2] > 1e-9)) {
        out(y, x) = 1;
        continue;
      }
      const double xs = s[0] / s[2], ys = s[1] / s[2];
      out(y, x) = !(xs > -0.5 && ys > -0.5 && xs < sw - 0.5 && ys < sh - 0.5);
    }
  return out;
}

}  // namespace fa
