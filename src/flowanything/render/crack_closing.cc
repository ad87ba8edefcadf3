#include "flowanything/render/crack_closing.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "flowanything/util/error.h"

namespace fa {

void CrackClosingOptions::Check() const {
  if (radius < 0 || radius > 8) throw Error("crack closing: radius must be in 0..8 px");
  if (!(max_disparity_gap >= 0)) throw Error("crack closing: max_disparity_gap must be >= 0");
  if (!(covered > 0 && covered <= 1)) throw Error("crack closing: covered must be in (0, 1]");
}

namespace {

// The pixels to close: uncovered ones that a morphological closing of the covered ones covers.
cv::Mat1b Cracks(const cv::Mat1b& covered, int radius) {
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {2 * radius + 1, 2 * radius + 1});
  cv::Mat1b closed;
  cv::morphologyEx(covered, closed, cv::MORPH_CLOSE, kernel, {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  return closed & ~covered;
}

// True if every sum and difference of up to `terms` floats whose nonzero magnitudes lie in
// [lo, hi] is exact in double: then any summation order, OpenCV's sliding box sums included, gives
// the same double, and so the same float.
bool SumsAreExact(double lo, double hi, int terms) {
  if (hi == 0) return true;
  if (!std::isfinite(hi) || !(lo > 0)) return false;
  int e_lo = 0, e_hi = 0;
  std::frexp(lo, &e_lo);  // lo in [2^(e_lo - 1), 2^e_lo): its float's lowest bit is >= 2^(e_lo - 24)
  std::frexp(hi * terms, &e_hi);  // every partial sum is below 2^e_hi
  return e_hi - (e_lo - 24) <= 52;
}

// The whole-image formulation, given the covered pixels and the cracks among the rest.
int CloseWithBoxFilters(TargetView& v, const CrackClosingOptions& o, const cv::Mat1b& covered, const cv::Mat1b& cracks) {
  if (cv::countNonZero(cracks) == 0) return 0;
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {2 * o.radius + 1, 2 * o.radius + 1});
  // Neighbour statistics over the covered pixels only: disparity range, colour and depth means.
  cv::Mat1f disp(v.depth.size(), 0.f), disp_lo(v.depth.size(), 1e30f);
  for (int y = 0; y < disp.rows; ++y)
    for (int x = 0; x < disp.cols; ++x)
      if (covered(y, x) && v.depth(y, x) > 0) disp(y, x) = disp_lo(y, x) = 1.f / v.depth(y, x);
  cv::Mat1f hi, lo;
  cv::dilate(disp, hi, kernel);
  cv::erode(disp_lo, lo, kernel);
  cv::Mat3f straight(v.colour.size(), cv::Vec3f(0, 0, 0));
  cv::Mat1f zw(v.depth.size(), 0.f);
  for (int y = 0; y < covered.rows; ++y)
    for (int x = 0; x < covered.cols; ++x)
      if (covered(y, x)) {
        straight(y, x) = v.colour(y, x) / v.coverage(y, x);
        zw(y, x) = v.depth(y, x);
      }
  cv::Mat3f csum;
  cv::Mat1f wsum, zsum;
  cv::boxFilter(straight, csum, -1, kernel.size(), {-1, -1}, false, cv::BORDER_CONSTANT);
  // Counts of covered neighbours, summed as integers (exact, like the float sums of 0/1 they replace).
  cv::boxFilter(covered / 255, wsum, CV_32F, kernel.size(), {-1, -1}, false, cv::BORDER_CONSTANT);
  cv::boxFilter(zw, zsum, -1, kernel.size(), {-1, -1}, false, cv::BORDER_CONSTANT);
  int n = 0;
  for (int y = 0; y < covered.rows; ++y)
    for (int x = 0; x < covered.cols; ++x) {
      if (!cracks(y, x) || wsum(y, x) <= 0 || !(hi(y, x) - lo(y, x) <= o.max_disparity_gap)) continue;
      v.colour(y, x) = csum(y, x) / wsum(y, x);
      v.depth(y, x) = zsum(y, x) / wsum(y, x);
      v.coverage(y, x) = 1.f;
      ++n;
    }
  return n;
}

constexpr uint32_t kInfBits = 0x7f800000u;

// One row's magnitude bits: |colour / coverage| per channel (as cv::Vec3f / float: times the
// reciprocal) and |depth| where covered, else 0.
void MagnitudeBits(const uchar* __restrict covered, const float* __restrict coverage, const float* __restrict colour,
                   const float* __restrict depth, int cols, uint32_t* __restrict cbits, uint32_t* __restrict zbits) {
  for (int x = 0; x < cols; ++x) {
    const float inv = 1.f / coverage[x];
    const uint32_t keep = covered[x] ? ~0u : 0u;
    for (int k = 0; k < 3; ++k) cbits[3 * x + k] = std::bit_cast<uint32_t>(std::abs(colour[3 * x + k] * inv)) & keep;
    zbits[x] = std::bit_cast<uint32_t>(std::abs(depth[x])) & keep;
  }
}

}  // namespace

int CloseCracksWholeImage(TargetView& v, const CrackClosingOptions& o) {
  o.Check();
  if (o.radius == 0 || o.max_disparity_gap <= 0) return 0;
  const cv::Mat1b covered = v.coverage >= o.covered;
  return CloseWithBoxFilters(v, o, covered, Cracks(covered, o.radius));
}

int CloseCracks(TargetView& v, const CrackClosingOptions& o) {
  o.Check();
  if (o.radius == 0 || o.max_disparity_gap <= 0) return 0;
  const cv::Mat1b covered = v.coverage >= o.covered;
  const cv::Mat1b cracks = Cracks(covered, o.radius);
  std::vector<cv::Point> todo;
  cv::findNonZero(cracks, todo);
  if (todo.empty()) return 0;
  // The neighbour sums are needed at the cracks only. Where they are exact in double (nearly
  // always: colours in 0..255, depths within 2^29 of each other), summing each window directly
  // gives what the whole-image box filters give; otherwise those are run.
  // The magnitude ranges of the straight colours and depths of covered pixels (nonzero ones), and
  // whether any is not finite. Magnitudes compare as their bits (non-negative floats sort as
  // unsigned integers, inf and NaN above every finite one), 0 where not covered, in loops that
  // vectorise: per row the bits, then their minimum (of the nonzero ones) and maximum.
  uint32_t c_lo = ~0u, c_hi = 0, z_lo = ~0u, z_hi = 0;  // c_lo, z_lo: nonzero minimum - 1
  const int cols = covered.cols;
  std::vector<uint32_t> cbits(3 * static_cast<size_t>(cols)), zbits(cols);
  for (int y = 0; y < covered.rows; ++y) {
    MagnitudeBits(covered[y], v.coverage[y], v.colour[y][0].val, v.depth[y], cols, cbits.data(), zbits.data());
    for (int i = 0; i < 3 * cols; ++i) c_lo = std::min(c_lo, cbits[i] - 1), c_hi = std::max(c_hi, cbits[i]);
    for (int x = 0; x < cols; ++x) z_lo = std::min(z_lo, zbits[x] - 1), z_hi = std::max(z_hi, zbits[x]);
  }
  const bool finite = c_hi < kInfBits && z_hi < kInfBits;
  const float inf = std::numeric_limits<float>::infinity();
  const float c_lo_f = c_lo == ~0u ? inf : std::bit_cast<float>(c_lo + 1), z_lo_f = z_lo == ~0u ? inf : std::bit_cast<float>(z_lo + 1);
  const float c_hi_f = finite ? std::bit_cast<float>(c_hi) : inf, z_hi_f = finite ? std::bit_cast<float>(z_hi) : inf;
  const int side = 2 * o.radius + 1;
  if (!SumsAreExact(c_lo_f, c_hi_f, side * side) || !SumsAreExact(z_lo_f, z_hi_f, side * side))
    return CloseWithBoxFilters(v, o, covered, cracks);
  // Every crack's statistics first, from the view as rendered; then the writes.
  struct Closed {
    cv::Point p;
    cv::Vec3f colour;
    float depth;
  };
  std::vector<Closed> closed;
  const int w = covered.cols, h = covered.rows, r = o.radius;
  for (const cv::Point& p : todo) {
    float hi = -std::numeric_limits<float>::infinity(), lo = std::numeric_limits<float>::infinity();
    double cs[3] = {0, 0, 0}, zs = 0;
    int count = 0;
    for (int y = std::max(0, p.y - r); y <= std::min(h - 1, p.y + r); ++y)
      for (int x = std::max(0, p.x - r); x <= std::min(w - 1, p.x + r); ++x) {
        // As the whole-image formulation: disparity 0 (low 1e30) where not covered or no depth.
        const bool with_depth = covered(y, x) && v.depth(y, x) > 0;
        const float d = with_depth ? 1.f / v.depth(y, x) : 0.f;
        hi = std::max(hi, d);
        lo = std::min(lo, with_depth ? d : 1e30f);
        if (!covered(y, x)) continue;
        const cv::Vec3f c = v.colour(y, x) / v.coverage(y, x);
        for (int k = 0; k < 3; ++k) cs[k] += c[k];
        zs += v.depth(y, x);
        ++count;
      }
    const float wsum = static_cast<float>(count);
    if (wsum <= 0 || !(hi - lo <= o.max_disparity_gap)) continue;
    const cv::Vec3f csum(static_cast<float>(cs[0]), static_cast<float>(cs[1]), static_cast<float>(cs[2]));
    closed.push_back({p, csum / wsum, static_cast<float>(zs) / wsum});
  }
  for (const Closed& c : closed) {
    v.colour(c.p) = c.colour;
    v.depth(c.p) = c.depth;
    v.coverage(c.p) = 1.f;
  }
  return static_cast<int>(closed.size());
}

}  // namespace fa
