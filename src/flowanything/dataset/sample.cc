#include "flowanything/dataset/sample.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <vector>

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
  std::vector<float> mag(flow.cols);
  for (int y = 0; y < flow.rows; ++y) {
    const float* f = flow[y][0].val;  // u, v interleaved
    const uchar* v = valid[y];
    const uchar* o = occ[y];
    // The row's magnitudes first, in loops without branches that vectorise; a row with a value
    // that is not finite (all exponent bits set) takes Magnitude's other path pixel by pixel.
    uint32_t special = 0;
    for (int i = 0; i < 2 * flow.cols; ++i) special |= (std::bit_cast<uint32_t>(f[i]) & 0x7f800000u) == 0x7f800000u;
    const bool finite = special == 0;
    for (int x = 0; x < flow.cols; ++x) {
      const float u = f[2 * x], w = f[2 * x + 1];
      mag[x] = static_cast<float>(std::sqrt(static_cast<double>(u) * u + static_cast<double>(w) * w));
    }
    if (!finite)
      for (int x = 0; x < flow.cols; ++x) mag[x] = Magnitude(f[2 * x], f[2 * x + 1]);
    // Then the sums in pixel order (an invalid pixel adds 0, which changes nothing; the maximum
    // ignores NaN, as std::max with the running maximum first does).
    for (int x = 0; x < flow.cols; ++x) {
      const bool in = v[x] != 0;
      const double m = in ? static_cast<double>(mag[x]) : 0.0;
      sum += m;
      s.flow_max = std::max(s.flow_max, m);
      n += in;
      n_occ += in & (o[x] != 0);
    }
  }
  s.flow_mean = n ? sum / n : 0;
  s.occluded_fraction = n ? static_cast<double>(n_occ) / n : 0;
  s.hole_fraction = static_cast<double>(cv::countNonZero(hole)) / hole.total();
  return s;
}

}  // namespace fa
