#include "flowanything/eval/metrics.h"

#include <cmath>
#include <limits>

#include "flowanything/util/check.h"

namespace fa {

void FlowCounts::Add(const FlowCounts& o) {
  pixels += o.pixels;
  epe_sum += o.epe_sum;
  outliers += o.outliers;
  over1 += o.over1;
  over3 += o.over3;
  over5 += o.over5;
}

FlowCounts CountFlowErrors(const cv::Mat2f& pred, const cv::Mat2f& gt, const cv::Mat1b& mask) {
  FA_CHECK(pred.size() == gt.size() && mask.size() == gt.size());  // callers check files' sizes
  FlowCounts c;
  for (int y = 0; y < gt.rows; ++y) {
    const cv::Vec2f* p = pred[y];
    const cv::Vec2f* g = gt[y];
    const uint8_t* m = mask[y];
    for (int x = 0; x < gt.cols; ++x) {
      if (!m[x]) continue;
      const double e = EndPointError(p[x], g[x]);
      ++c.pixels;
      c.epe_sum += e;
      c.outliers += IsKittiOutlier(e, g[x]);
      c.over1 += e >= 1.0;
      c.over3 += e >= 3.0;
      c.over5 += e >= 5.0;
    }
  }
  return c;
}

ImageMetrics MeansOf(const FlowCounts& c) {
  ImageMetrics m;
  m.pixels = c.pixels;
  if (c.pixels == 0) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    m.epe = m.fl_all = m.px1 = m.px3 = m.px5 = nan;
    return m;
  }
  const double n = static_cast<double>(c.pixels);
  m.epe = c.epe_sum / n;
  m.fl_all = 100.0 * c.outliers / n;
  m.px1 = 100.0 * c.over1 / n;
  m.px3 = 100.0 * c.over3 / n;
  m.px5 = 100.0 * c.over5 / n;
  return m;
}

SetMetrics Summarise(const std::vector<FlowCounts>& per_image) {
  SetMetrics s;
  s.images = static_cast<int>(per_image.size());
  FlowCounts total;
  ImageMetrics sum;
  for (const FlowCounts& c : per_image) {
    total.Add(c);
    if (c.pixels == 0) continue;
    const ImageMetrics m = MeansOf(c);
    ++s.images_counted;
    sum.epe += m.epe;
    sum.fl_all += m.fl_all;
    sum.px1 += m.px1;
    sum.px3 += m.px3;
    sum.px5 += m.px5;
  }
  s.pixels = total.pixels;
  const ImageMetrics pooled = MeansOf(total);
  const double k = s.images_counted > 0 ? 1.0 / s.images_counted : std::numeric_limits<double>::quiet_NaN();
  s.epe = {pooled.epe, sum.epe * k};
  s.fl_all = {pooled.fl_all, sum.fl_all * k};
  s.px1 = {pooled.px1, sum.px1 * k};
  s.px3 = {pooled.px3, sum.px3 * k};
  s.px5 = {pooled.px5, sum.px5 * k};
  return s;
}

}  // namespace fa
