#include "flowanything/mpi/rgbd_mpi.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"

namespace fa {

BackgroundLayer CompleteBackground(const cv::Mat3b& image, const cv::Mat1f& disparity, int band,
                                   double min_gap, double parallax_per_disparity, const cv::Mat1b& member,
                                   bool fill_outside) {
  const int w = image.cols, h = image.rows;
  BackgroundLayer bg{cv::Mat3f(h, w, cv::Vec3f(0, 0, 0)), cv::Mat1f(h, w, 0.f)};
  if (band <= 0) return bg;
  const bool all_members = member.empty();
  auto is_member = [&](int x, int y) { return all_members || member(y, x) != 0; };
  // A neighbour q is a source if it has an extended background (that value) or is a member (its
  // own surface); pixels outside the segment hold nothing.
  auto source = [&](int x, int y, float* p, cv::Vec3f* c) {
    if (bg.disparity(y, x) > 0) {
      *p = bg.disparity(y, x);
      *c = bg.colour(y, x);
      return true;
    }
    if (!is_member(x, y)) return false;
    *p = disparity(y, x);
    *c = cv::Vec3f(image(y, x));
    return true;
  };
  struct Fill {
    int idx;
    cv::Vec3f c;
    float p;
  };
  std::vector<int> candidates;
  std::vector<Fill> ring;
  cv::Mat1i seen(h, w, 0);
  {  // The first ring: members with a member 8-neighbour behind them by more than min_gap, and
     // pixels outside the segment beside a member (the region a moving object vacates).
    std::vector<std::vector<int>> per_chunk((h + 31) / 32);
    ParallelFor(h, 32, [&](int y0, int y1) {
      std::vector<int>& out = per_chunk[y0 / 32];
      for (int y = y0; y < y1; ++y)
        for (int x = 0; x < w; ++x) {
          const bool m = is_member(x, y);
          const float limit = static_cast<float>(disparity(y, x) - min_gap);
          bool start = false;
          for (int dy = -1; dy <= 1 && !start; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const int xx = x + dx, yy = y + dy;
              if (xx < 0 || yy < 0 || xx >= w || yy >= h || !is_member(xx, yy)) continue;
              if (m ? disparity(yy, xx) < limit : fill_outside) {
                start = true;
                break;
              }
            }
          if (start) out.push_back(y * w + x);
        }
    });
    for (const auto& c : per_chunk) candidates.insert(candidates.end(), c.begin(), c.end());
  }
  for (int step = 0; step < band && !candidates.empty(); ++step) {
    ring.clear();
    for (int i : candidates) {
      const int x = i % w, y = i / w;
      if (bg.disparity(y, x) > 0) continue;
      const bool m = is_member(x, y);
      if (!m && !fill_outside) continue;
      const float limit = m ? static_cast<float>(disparity(y, x) - min_gap) : std::numeric_limits<float>::infinity();
      cv::Vec3f c(0, 0, 0), qc;
      float p = 0, q;
      int n = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if ((dx | dy) == 0 || xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
          if (source(xx, yy, &q, &qc) && q < limit) {
            c += qc;
            p += q;
            ++n;
          }
        }
      // Ring `step` lies step + 1 pixels inside the edge; a gap of g in disparity opens at most
      // parallax_per_disparity * g pixels, so members stop there (plus a pixel of margin).
      const bool deep_enough = !m || parallax_per_disparity <= 0 ||
                               step < parallax_per_disparity * (disparity(y, x) - p / n) + 2;
      if (n > 0 && deep_enough) ring.push_back({i, c / n, p / n});
    }
    // Commit after the whole ring is computed, so each ring reads only earlier rings.
    candidates.clear();
    for (const Fill& f : ring) {
      bg.colour(f.idx / w, f.idx % w) = f.c;
      bg.disparity(f.idx / w, f.idx % w) = f.p;
    }
    for (const Fill& f : ring) {
      const int x = f.idx % w, y = f.idx / w;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= w || yy >= h || bg.disparity(yy, xx) > 0 || seen(yy, xx) == step + 1) continue;
          seen(yy, xx) = step + 1;
          candidates.push_back(yy * w + xx);
        }
    }
  }
  return bg;
}

namespace {

// Fractional plane position of disparity p: 0 at p_max, N-1 at p_min.
struct Bracket {
  int n0;
  float frac;
};
inline Bracket PlaneBracket(float p, double p_min, double p_max, int planes) {
  const double f = std::clamp((p_max - p) / (p_max - p_min), 0.0, 1.0) * (planes - 1);
  const int n0 = std::min(static_cast<int>(f), planes - 2);
  return {n0, static_cast<float>(f - n0)};
}

// PlaneBracket of p[0, n) into n0[], frac[], in a loop without branches that vectorises (the same
// operations per element, so the same values).
void PlaneBrackets(const float* __restrict p, int n, double p_min, double p_max, int planes, int* __restrict n0,
                   float* __restrict frac) {
  for (int x = 0; x < n; ++x) {
    const Bracket b = PlaneBracket(p[x], p_min, p_max, planes);
    n0[x] = b.n0;
    frac[x] = b.frac;
  }
}

// The close_gap walls of a row whose pixels and neighbours are all members: per pixel x in
// [1, w - 1) the smallest disparity among its 8-neighbours and itself that lies at most `gap` behind
// it (rows above, at and below y), in a loop without branches that vectorises.
void FarthestContinuousRow(const float* __restrict above, const float* __restrict at, const float* __restrict below, int w,
                           double gap, float* __restrict far) {
  for (int x = 1; x < w - 1; ++x) {
    const float limit = static_cast<float>(at[x] - gap);
    float f = at[x];
    for (const float* row : {above, at, below})
      for (int dx = -1; dx <= 1; ++dx) {
        const float q = row[x + dx];
        f = (q < f) & (q >= limit) ? q : f;
      }
    far[x] = f;
  }
}

}  // namespace

void RgbdMpiOptions::Check() const {
  if (planes < 2 || planes > 1024) throw OptionError("planes", ": must be in 2..1024, got " + std::to_string(planes));
  if (background_band < 0 || background_band > 4096)
    throw OptionError("background_band", ": must be in 0..4096 px, got " + std::to_string(background_band));
  if (!(std::isfinite(parallax_per_disparity) && parallax_per_disparity >= 0))
    throw OptionError("parallax_per_disparity", ": must be finite and >= 0");
  if (!(std::isfinite(close_gap) && close_gap >= 0 && close_gap <= 1024))
    throw OptionError("close_gap", ": must be in 0..1024 plane steps");
}

Mpi BuildRgbdMpi(const cv::Mat3b& image, const cv::Mat1f& disparity, double p_min, double p_max,
                 const RgbdMpiOptions& options, const cv::Mat1b& member) {
  options.Check();
  if (image.size() != disparity.size()) throw Error("MPI: image and disparity sizes differ");
  if (!member.empty() && member.size() != image.size()) throw Error("MPI: segment mask size differs from the image");
  const int planes = options.planes;
  const std::vector<float> depths = PlaneDepthsUniformInDisparity(planes, p_min, p_max);
  const double step = (p_max - p_min) / (planes - 1);
  // Two plane steps keep a background sample strictly behind its pixel's opaque back plane.
  BackgroundLayer bg;
  if (options.background_band > 0)
    bg = CompleteBackground(image, disparity, options.background_band, 2.01 * step, options.parallax_per_disparity,
                            member, options.fill_outside_segment);

  const int w = image.cols, h = image.rows;
  // Each pixel's planes, computed once for both passes: n0 < 0 no visible surface (outside the
  // segment), g0 < 0 no background sample.
  struct PixelPlanes {
    int n0, g0;
    float frac, gfrac;
    int wall_end;  // planes n0 + 2 .. wall_end - 1 hold the pixel's colour, opaque (close_gap)
  };
  // Not value-initialised (a 6 MB memset at 640x480): the first pass writes every pixel's entry.
  const std::unique_ptr<PixelPlanes[]> px(new PixelPlanes[static_cast<size_t>(w) * h]);
  // Out of the loops: cv::Mat::empty is not inline in OpenCV 4.6 (a call per pixel cost 40% here).
  const bool with_bg = !bg.disparity.empty(), all_members = member.empty();
  MpiBuilder b(w, h, depths);
  // Rows are independent in both passes (each touches only its own row of every plane): the first
  // finds each pixel's planes and marks them, the second sets them.
  const double wall_gap = options.close_gap * step;
  ParallelFor(h, 16, [&](int y0, int y1) {
    // Per row first, in loops that vectorise: each pixel's planes, and with close_gap its wall's
    // farthest disparity and that disparity's planes (interior pixels of a segment-free MPI).
    std::vector<int> s_n0(w), far_n0(w);
    std::vector<float> s_frac(w), far_row(w), far_frac(w);
    for (int y = y0; y < y1; ++y) {
      const float* d_row = disparity[y];
      PlaneBrackets(d_row, w, p_min, p_max, planes, s_n0.data(), s_frac.data());
      const bool row_walls = options.close_gap > 0 && all_members && y > 0 && y < h - 1 && w > 2;
      if (row_walls) {
        FarthestContinuousRow(disparity[y - 1], d_row, disparity[y + 1], w, wall_gap, far_row.data());
        PlaneBrackets(far_row.data() + 1, w - 2, p_min, p_max, planes, far_n0.data() + 1, far_frac.data() + 1);
      }
      for (int x = 0; x < w; ++x) {
        PixelPlanes& p = px[static_cast<size_t>(y) * w + x];
        p = {-1, -1, 0.f, 0.f, 0};
        const bool has_bg = with_bg && bg.disparity(y, x) > 0;
        const Bracket g = has_bg ? PlaneBracket(bg.disparity(y, x), p_min, p_max, planes) : Bracket{-1, 0.f};
        if (all_members || member(y, x)) {
          const Bracket s{s_n0[x], s_frac[x]};
          p.n0 = s.n0;
          p.frac = s.frac;
          if (has_bg && g.n0 > s.n0 + 1) p.g0 = g.n0, p.gfrac = g.frac;  // else it would share a plane
          if (options.close_gap > 0) {
            // The farthest continuous 8-neighbour behind this pixel: the wall reaches its back plane.
            // (The smallest qualifying disparity: the order of the neighbours does not matter.)
            float far = disparity(y, x);
            int far_plane = -1;  // far's n0 where already known
            if (row_walls && x > 0 && x < w - 1) {
              far = far_row[x];
              far_plane = far_n0[x];
            } else {
              const float limit = static_cast<float>(disparity(y, x) - wall_gap);
              for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) {
                  const int xx = x + dx, yy = y + dy;
                  if (xx < 0 || yy < 0 || xx >= w || yy >= h || (!all_members && !member(yy, xx))) continue;
                  const float q = disparity(yy, xx);
                  if (q < far && q >= limit) far = q;
                }
            }
            if (far < disparity(y, x)) {
              int end = (far_plane >= 0 ? far_plane : PlaneBracket(far, p_min, p_max, planes).n0) + 2;
              if (p.g0 >= 0) end = std::min(end, p.g0);
              if (end > s.n0 + 2) p.wall_end = end;
            }
          }
        } else if (has_bg) {
          p.g0 = g.n0, p.gfrac = g.frac;  // the vacated region: the background is all there is
        }
        if (p.n0 >= 0) {
          if (p.frac < 1.f) b.Mark(p.n0, x, y);
          b.Mark(p.n0 + 1, x, y);
          for (int n = p.n0 + 2; n < p.wall_end; ++n) b.Mark(n, x, y);
        }
        if (p.g0 >= 0) {
          if (p.gfrac < 1.f) b.Mark(p.g0, x, y);
          b.Mark(p.g0 + 1, x, y);
        }
      }
    }
  });
  b.Allocate();
  ParallelFor(h, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      MpiBuilder::RowSetter row(b, y);
      for (int x = 0; x < w; ++x) {
        const PixelPlanes& p = px[static_cast<size_t>(y) * w + x];
        const cv::Vec3f c(image(y, x));
        if (p.n0 >= 0) {
          if (p.frac < 1.f) row.Set(p.n0, x, c, 1.f - p.frac);
          row.Set(p.n0 + 1, x, c, 1.f);
          for (int n = p.n0 + 2; n < p.wall_end; ++n) row.Set(n, x, c, 1.f);
        }
        if (p.g0 >= 0) {
          const cv::Vec3f g = bg.colour(y, x);
          if (p.gfrac < 1.f) row.Set(p.g0, x, g, 1.f - p.gfrac);
          row.Set(p.g0 + 1, x, g, 1.f);
        }
      }
    }
  });
  return b.Finish();
}

int BackgroundBandFor(double focal, double max_translation, double p_min, double p_max, int width, int height) {
  const double parallax = focal * max_translation * (p_max - p_min);
  const int cap = std::max(width, height) / 2;
  return std::clamp(static_cast<int>(std::ceil(parallax)) + 2, 0, cap);
}

}  // namespace fa
