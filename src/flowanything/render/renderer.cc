#include "flowanything/render/renderer.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <memory>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"

namespace fa {

cv::Matx33d ViewPair::PlaneHomography(double depth) const {
  const cv::Matx33d plane_term(0, 0, motion.t[0] / depth, 0, 0, motion.t[1] / depth, 0, 0, motion.t[2] / depth);
  return target.K() * (motion.R + plane_term) * source.KInv();
}

namespace {

constexpr int kTile = 32;
constexpr float kOpaque = 1e-4f;  // transmittance below which nothing behind can show

struct PlaneWarp {
  float h[9];  // target pixel -> source pixel (homogeneous), row-major
  bool usable;
};

// Four floats side by side (a premultiplied sample, or an accumulator), with SSE where there is
// SSE: each lane gets the same IEEE operations as the scalar code, so the same values.
#if defined(__SSE2__)
struct F4 {
  __m128 v;
  static F4 Zero() { return {_mm_setzero_ps()}; }
  static F4 Load(const float* p) { return {_mm_loadu_ps(p)}; }
  void Store(float* p) const { _mm_storeu_ps(p, v); }
  F4 PlusTimes(F4 a, float w) const { return {_mm_add_ps(v, _mm_mul_ps(a.v, _mm_set1_ps(w)))}; }  // this + a * w
  float Last() const { return _mm_cvtss_f32(_mm_shuffle_ps(v, v, _MM_SHUFFLE(3, 3, 3, 3))); }
};
#else
struct F4 {
  float v[4];
  static F4 Zero() { return {{0, 0, 0, 0}}; }
  static F4 Load(const float* p) { return {{p[0], p[1], p[2], p[3]}}; }
  void Store(float* p) const { std::copy(v, v + 4, p); }
  F4 PlusTimes(F4 a, float w) const { return {{v[0] + a.v[0] * w, v[1] + a.v[1] * w, v[2] + a.v[2] * w, v[3] + a.v[3] * w}}; }
  float Last() const { return v[3]; }
};
#endif

// The runs of one source row of a plane, with a cursor remembered between lookups: along a
// target row the source x mostly grows, so the run found last is where the next search starts.
class RunCursor {
 public:
  explicit RunCursor(const MpiPlane& p) : p_(p) {}
  // The first run of row y ending after x (the only one that can hold x or x + 1), or nullptr.
  const MpiRun* Find(int x, int y) {
    if (y != y_) {
      y_ = y;
      begin_ = cur_ = p_.RunsBegin(y);
      end_ = p_.RunsEnd(y);
    } else if (cur_ != begin_ && cur_[-1].x_end > x) {
      cur_ = begin_;  // x went back: search from the row's start
    }
    while (cur_ != end_ && cur_->x_end <= x) ++cur_;
    return cur_ == end_ ? nullptr : cur_;
  }
  const MpiRun* end() const { return end_; }

 private:
  const MpiPlane& p_;
  int y_ = -2;  // no row (row -1 is a real query, above the image)
  const MpiRun *begin_ = nullptr, *end_ = nullptr, *cur_ = nullptr;
};

// Adds weight * sample(x, y .. x+1) of one source row to acc, the left tap first; taps outside
// the row's runs are transparent and add nothing.
inline void AccumulateRow(const MpiPlane& p, RunCursor& runs, int x0, int y, float wx0, float wx1, float wy, F4& acc) {
  const MpiRun* r = runs.Find(x0, y);
  if (!r || r->x_begin > x0 + 1) return;
  const Rgba* row = p.samples.data() + r->offset - r->x_begin;
  if (x0 >= r->x_begin) acc = acc.PlusTimes(F4::Load(row[x0].val), wx0 * wy);
  if (x0 + 1 < r->x_end) {
    acc = acc.PlusTimes(F4::Load(row[x0 + 1].val), wx1 * wy);
  } else if (++r != runs.end() && r->x_begin == x0 + 1) {
    acc = acc.PlusTimes(F4::Load(p.samples[r->offset].val), wx1 * wy);
  }
}

constexpr int kBlock = MpiPlane::kOccupancyBlock;  // the sub-tiles the occupancy index is tested for
static_assert(kTile % kBlock == 0);

// The source box (floor of the corners' positions, widened by a pixel for rounding) that the
// target box [x0, x1) x [y0, y1) maps into under h, or false where part of it lies behind the
// source camera (then nothing may be skipped).
inline bool SourceFootprint(const float* h, int x0, int y0, int x1, int y1, int width, int height, int box[4]) {
  float sx0 = 1e30f, sy0 = 1e30f, sx1 = -1e30f, sy1 = -1e30f;
  for (int c = 0; c < 4; ++c) {
    const float x = (c & 1) ? x1 - 1 : x0, y = (c & 2) ? y1 - 1 : y0;
    const float w = h[6] * x + h[7] * y + h[8];
    if (!(w > 1e-12f)) return false;
    const float sx = (h[0] * x + h[1] * y + h[2]) / w, sy = (h[3] * x + h[4] * y + h[5]) / w;
    sx0 = std::min(sx0, sx), sx1 = std::max(sx1, sx), sy0 = std::min(sy0, sy), sy1 = std::max(sy1, sy);
  }
  // Clamp before converting: near the vanishing line the footprint can be huge.
  auto to_int = [](float v, int hi) { return static_cast<int>(std::floor(std::clamp(v, -2.f, hi + 1.f))); };
  box[0] = to_int(sx0, width) - 1;
  box[1] = to_int(sy0, height) - 1;
  box[2] = to_int(sx1, width) + 2;
  box[3] = to_int(sy1, height) + 2;
  return true;
}

}  // namespace

TargetView RenderTarget(const Mpi& mpi, const ViewPair& views) {
  const int tw = views.target_width, th = views.target_height;
  TargetView out{cv::Mat3f(th, tw), cv::Mat1f(th, tw), cv::Mat1f(th, tw)};  // every pixel is written by its tile
  const int planes = static_cast<int>(mpi.planes.size());
  std::vector<PlaneWarp> warps(planes);
  for (int n = 0; n < planes; ++n) {
    const cv::Matx33d h = views.PlaneHomography(mpi.planes[n].depth);
    const double det = cv::determinant(h);
    warps[n].usable = std::isfinite(det) && std::abs(det) > 1e-12 && !mpi.planes[n].samples.empty();
    if (!warps[n].usable) continue;
    const cv::Matx33d inv = h.inv();
    for (int i = 0; i < 9; ++i) warps[n].h[i] = static_cast<float>(inv.val[i]);
  }
  const float width = static_cast<float>(mpi.width), height = static_cast<float>(mpi.height);
  const int tiles_x = (tw + kTile - 1) / kTile, tiles_y = (th + kTile - 1) / kTile;
  ParallelFor(tiles_x * tiles_y, 4, [&](int begin, int end) {
    // Per pixel of the tile: transmittance, the premultiplied colour and coverage (b, g, r, a side
    // by side) and the coverage-weighted depth.
    float T[kTile * kTile], zs[kTile * kTile];
    alignas(16) float acc[kTile * kTile * 4];
    for (int tile = begin; tile < end; ++tile) {
      const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
      const int x1 = std::min(tw, x0 + kTile), y1 = std::min(th, y0 + kTile);
      const int tcols = x1 - x0, count = tcols * (y1 - y0);
      std::fill(T, T + count, 1.f);
      std::fill(acc, acc + 4 * count, 0.f);
      std::fill(zs, zs + count, 0.f);
      // Per kBlock x kBlock part, its pixels still seen through (transmittance not below kOpaque,
      // NaN included: from NaN opacity); a part with none left is done. The tile's count leaves the
      // NaN ones out: it is done when only they are left (as the tile test always was).
      // And per row of a part (a tile row's kBlock pixels from a part's left edge), the same count.
      constexpr int kParts = kTile / kBlock;
      int part_left[kParts * kParts], row_left[kTile][kParts] = {};
      int tile_left = 0;
      for (int py = 0; py < kParts; ++py)
        for (int px = 0; px < kParts; ++px) {
          const int cols = std::clamp(x1 - (x0 + px * kBlock), 0, kBlock), rows = std::clamp(y1 - (y0 + py * kBlock), 0, kBlock);
          part_left[py * kParts + px] = cols * rows;
          tile_left += cols * rows;
          for (int r = 0; r < rows; ++r) row_left[py * kBlock + r][px] = cols;
        }
      for (int n = 0; n < planes; ++n) {
        if (!warps[n].usable) continue;
        const float* h = warps[n].h;
        const MpiPlane& plane = mpi.planes[n];
        // Skip the plane where the tile's source footprint holds no opacity (the index, constant
        // time) or no run.
        int tb[4];
        if (SourceFootprint(h, x0, y0, x1, y1, mpi.width, mpi.height, tb) &&
            (!plane.MayHold(tb[0], tb[1], tb[2], tb[3]) || !plane.Touches(tb[0], tb[1], tb[2], tb[3])))
          continue;
        const float depth = plane.depth;
        // Then, within the tile, each part already opaque, or whose footprint holds no opacity:
        // every tap there is transparent, which adds nothing.
        for (int by = y0; by < y1; by += kBlock)
        for (int bx = x0; bx < x1; bx += kBlock) {
        const int part = ((by - y0) / kBlock) * kParts + (bx - x0) / kBlock;
        if (part_left[part] == 0) continue;
        const int bx1 = std::min(x1, bx + kBlock), by1 = std::min(y1, by + kBlock);
        int box[4];
        if (SourceFootprint(h, bx, by, bx1, by1, mpi.width, mpi.height, box) &&
            !plane.MayHold(box[0], box[1], box[2], box[3]))
          continue;
        int opaque_now = 0, nan_now = 0;
        for (int y = by; y < by1; ++y) {
          int& row_todo = row_left[y - y0][(bx - x0) / kBlock];
          if (row_todo == 0) continue;
          int row_opaque = 0;
          const int base = (y - y0) * tcols;
          // The row's source positions first, in a branch-free loop the compiler vectorises: the
          // same IEEE operations per pixel as one at a time, so the same values. With them, per
          // pixel whether it samples the plane (in front of the camera and inside the plane) and
          // its taps' top-left (floor for v > -1: truncation, and -1 below zero), and the box of
          // all the row's taps.
          const int row_width = bx1 - bx;  // of this block (n is the plane)
          float ws[kBlock], xss[kBlock], yss[kBlock];
          int ixs[kBlock], iys[kBlock];
          int in_plane[kBlock];  // 0 or 1 (ints: the loop vectorises 8 wide)
          int lo_x = INT_MAX, lo_y = INT_MAX, hi_x = INT_MIN, hi_y = INT_MIN;
          for (int j = 0; j < kBlock; ++j) {
            const int x = bx + j;
            const float w = h[6] * x + h[7] * y + h[8];
            const float xs = (h[0] * x + h[1] * y + h[2]) / w, ys = (h[3] * x + h[4] * y + h[5]) / w;
            ws[j] = w;
            xss[j] = xs;
            yss[j] = ys;
            const bool in = (j < row_width) & (w > 1e-12f) & (xs > -1.f) & (ys > -1.f) & (xs < width) & (ys < height);
            const float cx = in ? xs : 0.f, cy = in ? ys : 0.f;  // converted only where in range
            const int ix = cx < 0 ? -1 : static_cast<int>(cx), iy = cy < 0 ? -1 : static_cast<int>(cy);
            ixs[j] = ix;
            iys[j] = iy;
            in_plane[j] = in;
          }
          for (int j = 0; j < kBlock; ++j) {  // integers only: this vectorises too
            const int keep = -in_plane[j];  // all ones where the pixel samples the plane
            lo_x = std::min(lo_x, (ixs[j] & keep) | (INT_MAX & ~keep)), hi_x = std::max(hi_x, (ixs[j] & keep) | (INT_MIN & ~keep));
            lo_y = std::min(lo_y, (iys[j] & keep) | (INT_MAX & ~keep)), hi_y = std::max(hi_y, (iys[j] & keep) | (INT_MIN & ~keep));
          }
          // Nothing to do where no pixel samples the plane or none of the taps, (ix .. ix + 1) x
          // (iy .. iy + 1) over the row, holds opacity (41% of the rows reaching here at 640x480,
          // 35% of the pixel visits).
          if (lo_x == INT_MAX || !plane.AnyOpaque(lo_x, lo_y, hi_x + 1, hi_y + 1)) continue;
          // The depth terms' numerators t * alpha * depth, divided by w after the row (where not 0:
          // a zero term adds nothing).
          float znum[kBlock] = {};
          RunCursor upper(plane), lower(plane);  // rows iy and iy + 1
          for (int x = bx; x < bx1; ++x) {
            const int i = base + (x - x0);
            if (T[i] < kOpaque || !in_plane[x - bx]) continue;
            const float xs = xss[x - bx], ys = yss[x - bx];
            const int ix = ixs[x - bx], iy = iys[x - bx];
            if (!plane.MayHold2x2(ix, iy)) continue;  // four transparent taps add nothing
            const float fx = xs - ix, fy = ys - iy;
            F4 s = F4::Zero();
            AccumulateRow(plane, upper, ix, iy, 1 - fx, fx, 1 - fy, s);
            AccumulateRow(plane, lower, ix, iy + 1, 1 - fx, fx, fy, s);
            const float alpha = s.Last();
            if (alpha <= 0) continue;
            const float t = T[i];
            F4::Load(acc + 4 * i).PlusTimes(s, t).Store(acc + 4 * i);
            znum[x - bx] = t * alpha * depth;
            const float left = t * (1 - std::min(alpha, 1.f));
            T[i] = left;
            row_opaque += left < kOpaque;
            nan_now += left != left && t == t;  // a NaN stays NaN
          }
          row_todo -= row_opaque;
          opaque_now += row_opaque;
          float* z = zs + base + (bx - x0);
          for (int j = 0; j < bx1 - bx; ++j) {  // a select, so that it vectorises
            const float q = znum[j] / ws[j];
            z[j] += znum[j] != 0 ? q : 0.f;
          }
        }
        part_left[part] -= opaque_now;
        tile_left -= opaque_now + nan_now;
        }
        if (tile_left == 0) break;
      }
      for (int y = y0; y < y1; ++y) {
        cv::Vec3f* c = out.colour[y];
        float* a = out.coverage[y];
        float* z = out.depth[y];
        for (int x = x0; x < x1; ++x) {
          const int i = (y - y0) * tcols + (x - x0);
          const float* p = acc + 4 * i;
          c[x] = cv::Vec3f(p[0], p[1], p[2]);
          a[x] = p[3];
          z[x] = p[3] > 0 ? zs[i] / p[3] : 0.f;
        }
      }
    }
  });
  return out;
}

SourceView RenderSource(const Mpi& mpi, const ViewPair& views) {
  const int w = mpi.width, h = mpi.height;
  SourceView out{cv::Mat2f(h, w), cv::Mat1f(h, w), cv::Mat1f(h, w), cv::Mat1b(h, w)};
  const int planes = static_cast<int>(mpi.planes.size());
  std::vector<cv::Matx33d> hs(planes);
  for (int n = 0; n < planes; ++n) hs[n] = views.PlaneHomography(mpi.planes[n].depth);
  ParallelFor(h, 16, [&](int begin, int end) {
    std::vector<float> T(w), ws(w), fu(w), fv(w), zt(w);
    std::vector<uint8_t> behind(w);
    std::vector<double> run_hz(w);
    std::vector<float> run_u(w), run_v(w), run_z(w);
    for (int y = begin; y < end; ++y) {
      std::fill(T.begin(), T.end(), 1.f);
      std::fill(ws.begin(), ws.end(), 0.f);
      std::fill(fu.begin(), fu.end(), 0.f);
      std::fill(fv.begin(), fv.end(), 0.f);
      std::fill(zt.begin(), zt.end(), 0.f);
      std::fill(behind.begin(), behind.end(), 0);
      for (int n = 0; n < planes; ++n) {
        const MpiPlane& p = mpi.planes[n];
        if (p.RowEmpty(y)) continue;
        const cv::Matx33d& H = hs[n];
        const double d = p.depth;
        for (const MpiRun *run = p.RunsBegin(y), *run_end = p.RunsEnd(y); run != run_end; ++run) {
        // The run's flows first, in a loop without branches (the divisions vectorise); a value
        // where hz <= 0 is computed but never used.
        for (int x = run->x_begin; x < run->x_end; ++x) {
          const double hx = H(0, 0) * x + H(0, 1) * y + H(0, 2);
          const double hy = H(1, 0) * x + H(1, 1) * y + H(1, 2);
          const double hz = H(2, 0) * x + H(2, 1) * y + H(2, 2);
          run_hz[x] = hz;
          run_u[x] = static_cast<float>(hx / hz - x);
          run_v[x] = static_cast<float>(hy / hz - y);
          run_z[x] = static_cast<float>(d * hz);
        }
        const Rgba* row = p.samples.data() + run->offset - run->x_begin;
        for (int x = run->x_begin; x < run->x_end; ++x) {
          const float a = row[x][3];
          if (a <= 0 || T[x] <= 0) continue;
          const float wgt = a * T[x];
          T[x] *= 1 - a;
          if (!(run_hz[x] > 1e-12)) {
            behind[x] = 1;
            continue;
          }
          ws[x] += wgt;
          fu[x] += wgt * run_u[x];
          fv[x] += wgt * run_v[x];
          zt[x] += wgt * run_z[x];
        }
        }
      }
      cv::Vec2f* f = out.flow[y];
      float* z = out.target_depth[y];
      float* c = out.coverage[y];
      uint8_t* v = out.valid[y];
      for (int x = 0; x < w; ++x) {
        c[x] = ws[x];
        const bool ok = ws[x] > 0.5f && !behind[x];
        v[x] = ok;
        f[x] = ws[x] > 0 ? cv::Vec2f(fu[x] / ws[x], fv[x] / ws[x]) : cv::Vec2f(0, 0);
        z[x] = ws[x] > 0 ? zt[x] / ws[x] : 0.f;
      }
    }
  });
  return out;
}

cv::Mat3b TargetImage(const TargetView& view) {
  // Per pixel colour / coverage (OpenCV's Vec3f / float: times 1 / coverage) where the coverage is
  // above 1e-6, else 0, rounded and saturated as cv::saturate_cast<uchar> does (round to nearest
  // even; NaN and values out of int range give 0). A factor 0 gives 0 or NaN, so 0 as well.
  const int w = view.colour.cols;
  cv::Mat3b img(view.colour.size());
  std::vector<float> factor(3 * static_cast<size_t>(w));
  for (int y = 0; y < img.rows; ++y) {
    const float* a = view.coverage[y];
    for (int x = 0; x < w; ++x) {
      const float f = a[x] > 1e-6f ? 1.f / a[x] : 0.f;
      factor[3 * x] = factor[3 * x + 1] = factor[3 * x + 2] = f;
    }
    const float* c = view.colour[y][0].val;
    uchar* out = img[y][0].val;
    int i = 0;
#if defined(__SSE2__)
    for (; i + 16 <= 3 * w; i += 16) {
      __m128i q[4];
      for (int k = 0; k < 4; ++k)
        q[k] = _mm_cvtps_epi32(_mm_mul_ps(_mm_loadu_ps(c + i + 4 * k), _mm_loadu_ps(factor.data() + i + 4 * k)));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i),
                       _mm_packus_epi16(_mm_packs_epi32(q[0], q[1]), _mm_packs_epi32(q[2], q[3])));
    }
#endif
    for (; i < 3 * w; ++i) out[i] = cv::saturate_cast<uchar>(c[i] * factor[i]);
  }
  return img;
}

cv::Mat1b OcclusionMask(const SourceView& source, const TargetView& target, double disparity_tolerance,
                        const cv::Mat1b& fill) {
  const int w = source.flow.cols, h = source.flow.rows;
  const int tw = target.depth.cols, th = target.depth.rows;
  cv::Mat1b occ(h, w, uchar(0));
  // Per target pixel, once (each is read by up to four source points), in loops that vectorise:
  // its coverage where it holds content (coverage and depth > 0, else 0) and 1 / depth.
  // Not value-initialised (3.7 MB of zeros at 640x480): the first pass writes every entry. A row
  // and one more entry past the end hold nothing: a view one pixel wide or high reads its quads'
  // second column or row there (with weight 0).
  const size_t entries = size_t(tw) * th, padded = entries + tw + 1;
  const std::unique_ptr<float[]> held(new float[padded]);
  const std::unique_ptr<double[]> inverse(new double[padded]);
  std::fill(held.get() + entries, held.get() + padded, 0.f);
  std::fill(inverse.get() + entries, inverse.get() + padded, 0.0);
  const bool with_fill = !fill.empty();
  if (with_fill && fill.size() != target.depth.size()) throw Error("occlusion: fill mask and target view sizes differ");
  ParallelFor(th, 16, [&](int begin, int end) {
    for (int y = begin; y < end; ++y) {
      const float* a = target.coverage[y];
      const float* z = target.depth[y];
      float* hr = held.get() + size_t(y) * tw;
      double* ir = inverse.get() + size_t(y) * tw;
      for (int x = 0; x < tw; ++x) {
        hr[x] = a[x] > 0 && z[x] > 0 ? a[x] : 0.f;
        ir[x] = z[x] > 0 ? 1.0 / z[x] : 0.0;
      }
      if (with_fill) {
        const uchar* f = fill[y];
        for (int x = 0; x < tw; ++x) hr[x] = f[x] ? 0.f : hr[x];
      }
    }
  });
  ParallelFor(h, 16, [&](int begin, int end) {
    std::vector<double> own(w);
    for (int y = begin; y < end; ++y) {
      const uchar* valid = source.valid[y];
      const cv::Vec2f* flow = source.flow[y];
      const float* own_depth = source.target_depth[y];
      for (int x = 0; x < w; ++x) own[x] = 1.0 / own_depth[x];  // used only where valid and seen
      uchar* o = occ[y];
      for (int x = 0; x < w; ++x) {
        if (!valid[x]) continue;
        const float xt = x + flow[x][0], yt = y + flow[x][1];
        if (!(xt >= 0 && yt >= 0 && xt <= tw - 1 && yt <= th - 1)) {
          o[x] = 1;
          continue;
        }
        const int ix = std::max(0, std::min(static_cast<int>(xt), tw - 2)), iy = std::max(0, std::min(static_cast<int>(yt), th - 2));
        const float fx = xt - ix, fy = yt - iy;
        double num = 0, den = 0;
        const float wts[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
        const size_t at = size_t(iy) * tw + ix;
        const size_t quad[4] = {at, at + 1, at + tw, at + tw + 1};
        for (int k = 0; k < 4; ++k) {  // selects, not branches: taps at edges are unpredictable
          const bool use = held[quad[k]] > 0 && wts[k] > 0;
          num = use ? std::max(num, inverse[quad[k]]) : num;  // the nearest content any tap sees
          den = use ? den + wts[k] * held[quad[k]] : den;
        }
        if (den < 0.5) {  // a hole: the point itself is not seen there either
          o[x] = 1;
          continue;
        }
        if (num > own[x] + disparity_tolerance) o[x] = 1;
      }
    }
  });
  return occ;
}

}  // namespace fa
