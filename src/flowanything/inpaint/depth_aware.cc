// Depth-aware hole filling (the paper's "depth-aware inpainting"): a hole in the target view is
// background that something moved off, so it is filled only from the far side of its border.
#include <algorithm>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "flowanything/inpaint/inpainter.h"

namespace fa {

cv::Mat1b FarSideSources(const cv::Mat1b& hole, const cv::Mat1f& depth) {
  cv::Mat1b known = hole == 0;
  cv::Mat1i cc, stats;
  cv::Mat centroids;
  const int n = cv::connectedComponentsWithStats(hole, cc, stats, centroids, 8, CV_32S);
  if (n <= 1) return known;
  const int w = hole.cols, h = hole.rows;
  // Each hole's border: the known pixels 8-adjacent to it.
  std::vector<float> lo(n, 1e30f), hi(n, 0.f);
  std::vector<std::vector<int>> border(n);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (hole(y, x) || !(depth(y, x) > 0)) continue;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= w || yy >= h || !hole(yy, xx)) continue;
          const int c = cc(yy, xx);
          if (border[c].empty() || border[c].back() != y * w + x) {
            border[c].push_back(y * w + x);
            lo[c] = std::min(lo[c], depth(y, x));
            hi[c] = std::max(hi[c], depth(y, x));
          }
        }
    }
  // Where a hole's border spans a real depth step, no colour may come from the near side (depth
  // below the midpoint of the border's range) anywhere within one hole size around the hole:
  // otherwise the coarse levels of the fill would still blend it in.
  for (int c = 1; c < n; ++c) {
    if (border[c].empty() || hi[c] < 1.1f * lo[c]) continue;
    const float mid = 0.5f * (lo[c] + hi[c]);
    const int bw = stats(c, cv::CC_STAT_WIDTH), bh = stats(c, cv::CC_STAT_HEIGHT), m = std::max(bw, bh);
    const cv::Rect r = cv::Rect(stats(c, cv::CC_STAT_LEFT) - m, stats(c, cv::CC_STAT_TOP) - m, bw + 2 * m, bh + 2 * m) &
                       cv::Rect(0, 0, w, h);
    for (int y = r.y; y < r.br().y; ++y)
      for (int x = r.x; x < r.br().x; ++x)
        if (!hole(y, x) && depth(y, x) < mid) known(y, x) = 0;
  }
  return known;
}

namespace {

class DepthAwareInpainter : public Inpainter {
 public:
  cv::Mat3b Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f& target_depth) const override {
    if (cv::countNonZero(hole) == 0) return image.clone();
    const cv::Mat3b filled = PullPushFill(image, FarSideSources(hole, target_depth));
    cv::Mat3b out = image.clone();
    filled.copyTo(out, hole);
    return out;
  }
  std::string Name() const override { return "depth"; }
};

}  // namespace

std::unique_ptr<Inpainter> MakeDepthAwareInpainter() { return std::make_unique<DepthAwareInpainter>(); }

}  // namespace fa
