#include "flowanything/dataset/sample.h"

#include <algorithm>
#include <cmath>

namespace fa {

namespace {

// std::hypot(float, float) without the libm call: glibc's hypotf squares and sums in double (each
// square exact, the sum rounded once, FMA or not) and rounds the square root to float; so does
// this, for finite values.
inline float Magnitude(float u, float v) {
  if (!std::isfinite(u) || !std::isfinite(v)) return std::hypot(u, v);
  return static_cast<float>(std::sqrt(static_cast<double>(u) * u + static_cast<double>(v) * v));
}

}  // namespace

PairStats ComputeStats(const cv::Mat2f& flow, const cv::Mat1b& valid, const cv::Mat1b& occ, const cv::Mat1b& hole) {
  PairStats s;
  double sum = 0;
  long n = 0, n_occ = 0;
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x) {
      if (!valid(y, x)) continue;
      const double m = Magnitude(flow(y, x)[0], flow(y, x)[1]);
      sum += m;
      s.flow_max = std::max(s.flow_max, m);
      ++n;
      n_occ += occ(y, x) != 0;
    }
  s.flow_mean = n ? sum / n : 0;
  s.occluded_fraction = n ? static_cast<double>(n_occ) / n : 0;
  s.hole_fraction = static_cast<double>(cv::countNonZero(hole)) / hole.total();
  return s;
}

}  // namespace fa
