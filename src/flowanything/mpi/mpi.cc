#include "flowanything/mpi/mpi.h"

#include <algorithm>
#include <climits>
#include <cmath>

#include "flowanything/util/error.h"

namespace fa {

bool MpiPlane::Touches(int x0, int y0, int x1, int y1) const {
  const int r0 = std::max(y0, row_begin), r1 = std::min(y1, row_end - 1);
  for (int y = r0; y <= r1; ++y)
    for (const MpiRun *r = RunsBegin(y), *e = RunsEnd(y); r != e && r->x_begin <= x1; ++r)
      if (r->x_end > x0) return true;
  return false;
}

void MpiPlane::ClearOpaque(int width, int height) {
  // Bits 0 .. width + 1 per row; MayHold2x2 reads the byte after bit x + 1's too, so one spare word
  // ends the last row.
  opaque_stride = (width + 2 + 63) / 64;
  opaque.assign(static_cast<size_t>(opaque_stride) * (height + 2) + 1, 0);
}

void MpiPlane::IndexBlocks(int width, int height) {
  constexpr int b = kOccupancyBlock;
  static_assert(64 % b == 0);
  occupancy_cols = (width + b - 1) / b;
  occupancy_rows = (height + b - 1) / b;
  const int stride = occupancy_cols + 1;
  occupancy.assign(static_cast<size_t>(stride) * (occupancy_rows + 1), 0);
  // Word k holds bits 64k .. 64k + 63, pixels x = 64k - 1 .. 64k + 62: blocks 64k / b - 1 (its
  // lowest bit alone) to 64k / b + 64 / b - 1.
  constexpr int kPerWord = 64 / b;
  constexpr uint64_t kBlockBits = (uint64_t{1} << b) - 1;
  for (int y = row_begin; y < row_end; ++y) {
    int* cell = &occupancy[static_cast<size_t>(y / b + 1) * stride + 1];
    const uint64_t* bits = &opaque[static_cast<size_t>(y + 1) * opaque_stride];
    for (int k = 0; k < opaque_stride; ++k) {
      const uint64_t word = bits[k];
      if (!word) continue;
      const int first = k * kPerWord;  // the block of pixel 64k
      if ((word & 1) && first > 0) cell[first - 1] = 1;
      for (int j = 0; j < kPerWord; ++j)
        if ((word >> (1 + j * b)) & kBlockBits && first + j < occupancy_cols) cell[first + j] = 1;
    }
  }
  for (int by = 1; by <= occupancy_rows; ++by)
    for (int bx = 1; bx <= occupancy_cols; ++bx) {
      int& v = occupancy[static_cast<size_t>(by) * stride + bx];
      v += occupancy[static_cast<size_t>(by - 1) * stride + bx] + occupancy[static_cast<size_t>(by) * stride + bx - 1] -
           occupancy[static_cast<size_t>(by - 1) * stride + bx - 1];
    }
}

bool MpiPlane::MayHold(int x0, int y0, int x1, int y1) const {
  if (occupancy.empty()) return true;
  constexpr int b = kOccupancyBlock;
  const int bx0 = std::max(0, x0) / b, by0 = std::max(0, y0) / b;
  const int bx1 = std::min(occupancy_cols - 1, x1 / b), by1 = std::min(occupancy_rows - 1, y1 / b);
  if (x1 < 0 || y1 < 0 || bx0 > bx1 || by0 > by1) return false;
  const int stride = occupancy_cols + 1;
  auto at = [&](int by, int bx) { return occupancy[static_cast<size_t>(by) * stride + bx]; };
  return at(by1 + 1, bx1 + 1) - at(by0, bx1 + 1) - at(by1 + 1, bx0) + at(by0, bx0) > 0;
}

size_t Mpi::StoredSamples() const {
  size_t n = 0;
  for (const auto& p : planes) n += p.StoredSamples();
  return n;
}

MpiBuilder::MpiBuilder(int width, int height, const std::vector<float>& plane_depths)
    : width_(width), height_(height), words_((width + 63) / 64) {
  marked_.assign(plane_depths.size() * static_cast<size_t>(height) * words_, 0);
  mpi_.width = width;
  mpi_.height = height;
  mpi_.planes.resize(plane_depths.size());
  for (size_t i = 0; i < plane_depths.size(); ++i) mpi_.planes[i].depth = plane_depths[i];
}

void MpiBuilder::Allocate() {
  for (size_t n = 0; n < mpi_.planes.size(); ++n) {
    MpiPlane& p = mpi_.planes[n];
    const uint64_t* bits = &marked_[n * height_ * static_cast<size_t>(words_)];
    auto row_any = [&](int y) {
      for (int k = 0; k < words_; ++k)
        if (bits[static_cast<size_t>(y) * words_ + k]) return true;
      return false;
    };
    int first = height_, last = -1;
    for (int y = 0; y < height_; ++y)
      if (row_any(y)) first = std::min(first, y), last = y;
    p.runs.clear();
    if (last < 0) {
      p.row_begin = p.row_end = 0;
      p.row_runs.assign(1, 0);
      p.samples.clear();
      continue;
    }
    p.row_begin = first;
    p.row_end = last + 1;
    p.row_runs.assign(p.row_end - p.row_begin + 1, 0);
    int total = 0;
    for (int y = first; y <= last; ++y) {
      p.row_runs[y - first] = static_cast<int>(p.runs.size());
      const uint64_t* row = bits + static_cast<size_t>(y) * words_;
      int x = 0;
      while (x < width_) {
        // The next marked pixel at or after x, b, and the first unmarked one after it, e (bits
        // past the width are never set).
        int k = x / 64;
        uint64_t word = row[k] & (~uint64_t{0} << (x % 64));
        while (!word && ++k < words_) word = row[k];
        if (!word) break;
        const int b = k * 64 + __builtin_ctzll(word);
        uint64_t gap = ~row[k] & (~uint64_t{0} << (b % 64));
        while (!gap && ++k < words_) gap = ~row[k];
        const int e = gap ? std::min(width_, k * 64 + __builtin_ctzll(gap)) : width_;
        if (static_cast<int>(p.runs.size()) > p.row_runs[y - first] && b - p.runs.back().x_end < kRunGap) {
          total += e - p.runs.back().x_end;  // close to this row's last run (the last allocated): extend it
          p.runs.back().x_end = e;
        } else {
          p.runs.push_back({b, e, total});
          total += e - b;
        }
        x = e;
      }
    }
    p.row_runs[last + 1 - first] = static_cast<int>(p.runs.size());
    p.samples.assign(total, Rgba(0, 0, 0, 0));
  }
  for (MpiPlane& p : mpi_.planes) p.ClearOpaque(width_, height_);
  marked_.clear();
  marked_.shrink_to_fit();
}

Mpi MpiBuilder::Finish() {
  for (MpiPlane& p : mpi_.planes) p.IndexBlocks(width_, height_);
  return std::move(mpi_);
}

Mpi RestrictToSegment(const Mpi& mpi, const cv::Mat1b& member) {
  if (member.size() != cv::Size(mpi.width, mpi.height)) throw Error("MPI: segment mask size differs from the MPI");
  Mpi out = mpi;
  for (MpiPlane& p : out.planes)
    for (int y = p.row_begin; y < p.row_end; ++y)
      for (const MpiRun *r = p.RunsBegin(y), *e = p.RunsEnd(y); r != e; ++r)
        for (int x = r->x_begin; x < r->x_end; ++x)
          if (!member(y, x)) p.samples[r->offset + x - r->x_begin] = Rgba(0, 0, 0, 0);
  return out;
}

std::vector<float> PlaneDepthsUniformInDisparity(int planes, double p_min, double p_max) {
  if (planes < 2) throw OptionError("planes", ": need at least 2 planes");
  if (!(p_min > 0 && p_max > p_min)) throw Error("plane range: need 0 < p_min < p_max");
  std::vector<float> d(planes);
  for (int n = 0; n < planes; ++n) {
    const double p = p_max - n * (p_max - p_min) / (planes - 1);
    d[n] = static_cast<float>(1.0 / p);
  }
  return d;
}

namespace {

void CheckPlanes(const std::vector<cv::Mat>& colour, const std::vector<cv::Mat>& second,
                 const std::vector<float>& depths) {
  if (colour.empty() || colour.size() != second.size() || colour.size() != depths.size())
    throw Error("MPI: colour, opacity and depth need one entry per plane");
  for (size_t n = 0; n < colour.size(); ++n) {
    if (colour[n].type() != CV_32FC3 || second[n].type() != CV_32FC1 ||
        colour[n].size() != colour[0].size() || second[n].size() != colour[0].size())
      throw Error("MPI: plane " + std::to_string(n) + " has the wrong type or size");
  }
}

}  // namespace

Mpi MpiFromOpacity(const std::vector<cv::Mat>& colour, const std::vector<cv::Mat>& opacity,
                   const std::vector<float>& plane_depths) {
  CheckPlanes(colour, opacity, plane_depths);
  const int w = colour[0].cols, h = colour[0].rows;
  constexpr float kTransparent = 1e-6f;
  MpiBuilder b(w, h, plane_depths);
  for (size_t n = 0; n < colour.size(); ++n)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        if (opacity[n].at<float>(y, x) > kTransparent) b.Mark(static_cast<int>(n), x, y);
  b.Allocate();
  for (size_t n = 0; n < colour.size(); ++n)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const float a = std::clamp(opacity[n].at<float>(y, x), 0.f, 1.f);
        if (a > kTransparent) b.Set(static_cast<int>(n), x, y, colour[n].at<cv::Vec3f>(y, x), a);
      }
  return b.Finish();
}

Mpi MpiFromDensity(const std::vector<cv::Mat>& colour, const std::vector<cv::Mat>& density,
                   const std::vector<float>& plane_depths) {
  CheckPlanes(colour, density, plane_depths);
  std::vector<cv::Mat> opacity(density.size());
  for (size_t n = 0; n < density.size(); ++n) {
    const double delta = n + 1 < plane_depths.size() ? plane_depths[n + 1] - plane_depths[n] : 1e3;
    cv::Mat e;
    cv::exp(-delta * cv::max(density[n], 0.0), e);
    opacity[n] = 1.0 - e;
  }
  return MpiFromOpacity(colour, opacity, plane_depths);
}

}  // namespace fa
