#include "flowanything/train/sparse_resize.h"

#include <cmath>

namespace fa::train {

void ResizeSparseFlowMap(const cv::Mat2f& flow, const cv::Mat1f& valid, double fx, double fy, cv::Mat2f* flow_out,
                         cv::Mat1f* valid_out) {
  // np.round / Python round: half to even; std::nearbyint in the default rounding mode does that.
  const int ht1 = static_cast<int>(std::nearbyint(flow.rows * fy));
  const int wd1 = static_cast<int>(std::nearbyint(flow.cols * fx));
  cv::Mat2f f1(ht1, wd1, cv::Vec2f(0.f, 0.f));
  cv::Mat1f v1(ht1, wd1, 0.f);
  // The official code multiplies float32 coordinates and flow by [fx, fy] (float64), then rounds.
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x) {
      if (!(valid(y, x) >= 1.f)) continue;
      const int xx = static_cast<int>(std::nearbyint(x * fx));
      const int yy = static_cast<int>(std::nearbyint(y * fy));
      if (xx <= 0 || xx >= wd1 || yy <= 0 || yy >= ht1) continue;
      const cv::Vec2f f = flow(y, x);
      f1(yy, xx) = cv::Vec2f(static_cast<float>(f[0] * fx), static_cast<float>(f[1] * fy));
      v1(yy, xx) = 1.f;
    }
  *flow_out = f1;
  *valid_out = v1;
}

}  // namespace fa::train
