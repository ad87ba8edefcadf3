#pragma once
// The multiplane image (DESIGN.md section 3): N fronto-parallel planes on the source pixel grid,
// front to back, each with premultiplied colour and opacity. Planes are stored sparsely because
// an MPI made from RGB-D puts each pixel on only two to four of its 64 planes: per row a few runs
// [x_begin, x_end) of pixels that may be non-transparent (runs closer than kRunGap merge),
// everything else transparent. The renderer reads only this type, so any producer (the built-in
// RGB-D builder, a network) can fill it.
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {

// One premultiplied sample: (A*B, A*G, A*R, A), colour in 0..255 (OpenCV's BGR order), A in [0,1].
using Rgba = cv::Vec4f;

// Samples [offset, offset + x_end - x_begin) of `samples` hold pixels x_begin .. x_end - 1 of a row.
struct MpiRun {
  int x_begin = 0, x_end = 0, offset = 0;
};

struct MpiPlane {
  float depth = 0;                 // d_n, distance along the optical axis
  int row_begin = 0, row_end = 0;  // rows that hold anything
  std::vector<int> row_runs;       // row y's runs are runs[row_runs[y - row_begin] .. row_runs[y - row_begin + 1])
  std::vector<MpiRun> runs;        // per row sorted by x, disjoint
  std::vector<Rgba> samples;

  // Row y's runs as [begin, end); empty outside [row_begin, row_end).
  const MpiRun* RunsBegin(int y) const { return y < row_begin || y >= row_end ? nullptr : runs.data() + row_runs[y - row_begin]; }
  const MpiRun* RunsEnd(int y) const { return y < row_begin || y >= row_end ? nullptr : runs.data() + row_runs[y - row_begin + 1]; }
  // The stored sample at (x, y), or nullptr where the plane is transparent.
  const Rgba* At(int x, int y) const {
    for (const MpiRun *r = RunsBegin(y), *e = RunsEnd(y); r != e && r->x_begin <= x; ++r)
      if (x < r->x_end) return &samples[r->offset + x - r->x_begin];
    return nullptr;
  }
  bool RowEmpty(int y) const { return RunsBegin(y) == RunsEnd(y); }
  // True if any stored run touches the source box [x0, x1] x [y0, y1] (inclusive).
  bool Touches(int x0, int y0, int x1, int y1) const;
  size_t StoredSamples() const { return samples.size(); }

  // A renderer's index: which kOccupancyBlock x kOccupancyBlock source blocks hold a sample with
  // opacity, as a summed-area table. MpiBuilder makes it; it may only over-state (a copy whose
  // samples were then cleared, as RestrictToSegment makes, stays correct). Empty: not made.
  static constexpr int kOccupancyBlock = 16;
  int occupancy_cols = 0, occupancy_rows = 0;
  std::vector<int> occupancy;  // (occupancy_rows + 1) x (occupancy_cols + 1)
  // And per pixel: bit x + 1 of words [(y + 1) * opaque_stride, ...) is set where (x, y) has
  // opacity (the offsets make x = -1 and the rows y = -1 and y = height addressable, all clear).
  int opaque_stride = 0;
  std::vector<uint64_t> opaque;
  // Sizes the per-pixel bits for a width x height plane, all clear.
  void ClearOpaque(int width, int height);
  void SetOpaque(int x, int y) {
    opaque[static_cast<size_t>(y + 1) * opaque_stride + ((x + 1) >> 6)] |= uint64_t{1} << ((x + 1) & 63);
  }
  // The block table from the per-pixel bits.
  void IndexBlocks(int width, int height);
  // False only if none of (x, y), (x + 1, y), (x, y + 1), (x + 1, y + 1) has opacity, for
  // -1 <= x < width and -1 <= y < height (true where the index is not made).
  bool MayHold2x2(int x, int y) const {
    if (opaque.empty()) return true;
    // Bits x + 1 and x + 2 of rows y and y + 1, as two bytes from byte (x + 1) / 8 of each.
    static_assert(std::endian::native == std::endian::little, "the words' bits are read as bytes");
    const unsigned char* row = reinterpret_cast<const unsigned char*>(opaque.data() + static_cast<size_t>(y + 1) * opaque_stride);
    const size_t byte = static_cast<size_t>(x + 1) >> 3, below = static_cast<size_t>(opaque_stride) * 8;
    uint16_t a, b;
    std::memcpy(&a, row + byte, 2);
    std::memcpy(&b, row + below + byte, 2);
    return (((a | b) >> ((x + 1) & 7)) & 3) != 0;
  }
  // False only if no sample in the source box [x0, x1] x [y0, y1] (inclusive) has opacity
  // (true where the index is not made).
  bool MayHold(int x0, int y0, int x1, int y1) const;
  // The same from the per-pixel bits, exact, for a box within -1 <= x <= width, -1 <= y <= height
  // of a few rows (it reads each row's words).
  bool AnyOpaque(int x0, int y0, int x1, int y1) const {
    if (opaque.empty()) return true;
    y0 = std::max(y0, row_begin), y1 = std::min(y1, row_end - 1);
    const int k0 = (x0 + 1) >> 6, k1 = (x1 + 1) >> 6;
    const uint64_t first = ~uint64_t{0} << ((x0 + 1) & 63), last = ~uint64_t{0} >> (63 - ((x1 + 1) & 63));
    for (int y = y0; y <= y1; ++y) {
      const uint64_t* row = opaque.data() + static_cast<size_t>(y + 1) * opaque_stride;
      if (k0 == k1) {
        if (row[k0] & first & last) return true;
        continue;
      }
      if (row[k0] & first || row[k1] & last) return true;
      for (int k = k0 + 1; k < k1; ++k)
        if (row[k]) return true;
    }
    return false;
  }
};

struct Mpi {
  int width = 0, height = 0;
  std::vector<MpiPlane> planes;  // front to back: planes[0] is the nearest

  size_t StoredSamples() const;
};

// Builds an Mpi in two passes over the same entries: first Mark every (plane, x, y) that will be
// written, then Allocate, then Set them (each at most once). Unset marked samples stay transparent.
// Set records where opacity is, so Finish makes the renderer's index without reading the samples.
class MpiBuilder {
 public:
  // Marked pixels of a row closer than this many unmarked ones share a run.
  static constexpr int kRunGap = 8;
  MpiBuilder(int width, int height, const std::vector<float>& plane_depths);
  // Rows are independent: threads may mark different rows at once.
  void Mark(int plane, int x, int y) {
    marked_[(static_cast<size_t>(plane) * height_ + y) * words_ + x / 64] |= uint64_t{1} << (x % 64);
  }
  void Allocate();
  // Writes straight (non-premultiplied) colour c with opacity a at a marked pixel.
  void Set(int plane, int x, int y, const cv::Vec3f& c, float a) {
    MpiPlane& p = mpi_.planes[plane];
    // The run holding x: the last one starting at or before it.
    const MpiRun* r = std::upper_bound(p.RunsBegin(y), p.RunsEnd(y), x, [](int v, const MpiRun& run) { return v < run.x_begin; }) - 1;
    Put(p, *r, x, y, c, a);
  }
  // Set for one row, x increasing per plane (as a scan of the row makes them): no search. Rows
  // are independent: threads may set different rows at once.
  class RowSetter {
   public:
    RowSetter(MpiBuilder& b, int y) : planes_(b.mpi_.planes), y_(y), at_(b.mpi_.planes.size(), nullptr) {}
    void Set(int plane, int x, const cv::Vec3f& c, float a) {
      MpiPlane& p = planes_[plane];
      const MpiRun*& r = at_[plane];
      if (!r) r = p.RunsBegin(y_);
      while (x >= r->x_end) ++r;
      Put(p, *r, x, y_, c, a);
    }

   private:
    std::vector<MpiPlane>& planes_;
    int y_;
    std::vector<const MpiRun*> at_;
  };
  // The MPI, with each plane's occupancy index made.
  Mpi Finish();

 private:
  // The premultiplied sample of (x, y) in run r of plane p, and its opacity bit.
  static void Put(MpiPlane& p, const MpiRun& r, int x, int y, const cv::Vec3f& c, float a) {
    p.samples[r.offset + x - r.x_begin] = Rgba(c[0] * a, c[1] * a, c[2] * a, a);
    if (a > 0) p.SetOpaque(x, y);
  }
  int width_, height_, words_;
  std::vector<uint64_t> marked_;  // per plane and row: a bit per pixel
  Mpi mpi_;
};

// Plane depths uniform in disparity from p_max (plane 0) to p_min (plane N-1), DESIGN.md section 3.
std::vector<float> PlaneDepthsUniformInDisparity(int planes, double p_min, double p_max);

// One segment of an MPI (DESIGN.md section 5): A_n^k = A_n M_k, member nonzero = M_k = 1.
Mpi RestrictToSegment(const Mpi& mpi, const cv::Mat1b& member);

// A network MPI: straight colour (CV_32FC3, 0..255 BGR) and density (CV_32FC1) per plane.
// Opacity A_n = 1 - exp(-delta_n sigma_n), delta_n = d_{n+1} - d_n, the last delta 1e3.
Mpi MpiFromDensity(const std::vector<cv::Mat>& colour, const std::vector<cv::Mat>& density,
                   const std::vector<float>& plane_depths);
// The same from opacity directly.
Mpi MpiFromOpacity(const std::vector<cv::Mat>& colour, const std::vector<cv::Mat>& opacity,
                   const std::vector<float>& plane_depths);

}  // namespace fa
