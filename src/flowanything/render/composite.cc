#include "flowanything/render/composite.h"

#include <algorithm>

#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"

namespace fa {

TargetView CompositeByDepth(const std::vector<TargetView>& segments, bool hard_objects, cv::Mat1b* front) {
  if (segments.empty()) throw Error("composite: no segments");
  if (segments.size() > 255) throw Error("composite: more than 255 segments");
  if (front) *front = cv::Mat1b(segments[0].coverage.size(), uchar(0));
  if (segments.size() == 1) return segments[0];
  const int w = segments[0].colour.cols, h = segments[0].colour.rows;
  const int k = static_cast<int>(segments.size());
  TargetView out{cv::Mat3f(h, w), cv::Mat1f(h, w), cv::Mat1f(h, w)};
  ParallelFor(h, 16, [&](int y0, int y1) {
    std::vector<int> order(k);
    for (int y = y0; y < y1; ++y)
      for (int x = 0; x < w; ++x) {
        int n = 0;
        for (int s = 0; s < k; ++s)
          if (segments[s].coverage(y, x) > 0) order[n++] = s;
        // Nearest first; ties keep segment order (deterministic).
        std::stable_sort(order.begin(), order.begin() + n,
                         [&](int a, int b) { return segments[a].depth(y, x) < segments[b].depth(y, x); });
        float t = 1.f, cov = 0.f, z = 0.f, best = 0.f;
        int best_segment = 0;
        cv::Vec3f c(0, 0, 0);
        for (int i = 0; i < n && t > 1e-6f; ++i) {
          const TargetView& s = segments[order[i]];
          float a = std::min(s.coverage(y, x), 1.f);
          cv::Vec3f ci = s.colour(y, x);
          // Object silhouettes are snapped at half coverage: the source mask is binary, so an
          // object pixel stays pure object colour instead of blending with a background it never had.
          if (order[i] > 0 && hard_objects) {
            if (a < 0.5f) continue;
            ci /= a;
            a = 1.f;
          }
          c += ci * t;
          cov += t * a;
          if (t * a > best) best = t * a, best_segment = order[i];
          z += t * a * s.depth(y, x);
          t *= 1 - a;
        }
        out.colour(y, x) = c;
        out.coverage(y, x) = cov;
        out.depth(y, x) = cov > 0 ? z / cov : 0.f;
        if (front) (*front)(y, x) = static_cast<uchar>(best_segment);
      }
  });
  return out;
}

SourceView SelectByLabel(const std::vector<SourceView>& views, const cv::Mat1b& labels) {
  if (views.size() == 1) return views[0];
  SourceView out{views[0].flow.clone(), views[0].target_depth.clone(), views[0].coverage.clone(), views[0].valid.clone()};
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x) {
      const int k = labels(y, x);
      if (k == 0) continue;
      if (k >= static_cast<int>(views.size())) throw Error("composite: label without a view");
      out.flow(y, x) = views[k].flow(y, x);
      out.target_depth(y, x) = views[k].target_depth(y, x);
      out.coverage(y, x) = views[k].coverage(y, x);
      out.valid(y, x) = views[k].valid(y, x);
    }
  return out;
}

}  // namespace fa
