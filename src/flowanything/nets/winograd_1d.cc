#include "flowanything/nets/winograd_1d.h"

#include "flowanything/nets/layers.h"
#include "flowanything/nets/parallel.h"

#include <ATen/Parallel.h>
#include <ATen/record_function.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <utility>
#include <vector>

namespace fa::nets {
namespace {

constexpr int kOut = 4, kTaps = 5, kIn = kOut + kTaps - 1;  // F(4, 5): 8 inputs per tile

struct Transforms {
  std::array<std::array<float, kIn>, kIn> bt;    // B^T: tile -> transformed tile
  std::array<std::array<float, kTaps>, kIn> g;   // G: kernel -> transformed kernel
  std::array<std::array<float, kIn>, kOut> at;   // A^T: products -> outputs
};

// Toom-Cook for the linear convolution s = g * h (deg 4 and 3, 8 coefficients): s = C [(E5 g) . (E4 h)]
// with E_n the evaluation of a degree n-1 polynomial at the points (infinity: the leading
// coefficient) and C = E8^-1 the interpolation. The correlation y_o = sum_i g_i d_(o+i) is its
// transpose in h: y = E4^T [(E5 g) . (C^T d)], so B^T = C^T, G = E5, A^T = E4^T.
Transforms MakeTransforms() {
  const std::array<long double, kIn - 1> points = {0.0L, 1.0L, -1.0L, 2.0L, -2.0L, 0.5L, -0.5L};
  const auto evaluation = [&](int n, int row, int col) -> long double {  // E_n[row][col]
    if (row == kIn - 1) return col == n - 1 ? 1.0L : 0.0L;               // infinity
    return std::pow(points[row], static_cast<long double>(col));
  };
  // C = E8^-1 by Gauss-Jordan elimination with partial pivoting.
  std::array<std::array<long double, 2 * kIn>, kIn> m{};
  for (int r = 0; r < kIn; ++r) {
    for (int c = 0; c < kIn; ++c) m[r][c] = evaluation(kIn, r, c);
    m[r][kIn + r] = 1.0L;
  }
  for (int c = 0; c < kIn; ++c) {
    int pivot = c;
    for (int r = c + 1; r < kIn; ++r) {
      if (std::fabs(m[r][c]) > std::fabs(m[pivot][c])) pivot = r;
    }
    std::swap(m[c], m[pivot]);
    const long double d = m[c][c];
    for (auto& v : m[c]) v /= d;
    for (int r = 0; r < kIn; ++r) {
      if (r == c) continue;
      const long double f = m[r][c];
      for (int k = 0; k < 2 * kIn; ++k) m[r][k] -= f * m[c][k];
    }
  }
  Transforms t{};
  for (int j = 0; j < kIn; ++j) {
    for (int i = 0; i < kIn; ++i) t.bt[j][i] = static_cast<float>(m[i][kIn + j]);  // (C^T)[j][i] = C[i][j]
    for (int i = 0; i < kTaps; ++i) t.g[j][i] = static_cast<float>(evaluation(kTaps, j, i));
    for (int o = 0; o < kOut; ++o) t.at[o][j] = static_cast<float>(evaluation(kOut, j, o));
  }
  return t;
}

const Transforms& F45() {
  static const Transforms t = MakeTransforms();
  return t;
}

}  // namespace

torch::Tensor Winograd1dWeights(const torch::Tensor& weight) {
  const bool shape = weight.dim() == 4 && ((weight.size(2) == 1 && weight.size(3) == kTaps) ||
                                           (weight.size(2) == kTaps && weight.size(3) == 1));
  if (!shape || weight.scalar_type() != torch::kFloat) {
    throw std::invalid_argument("Winograd1dWeights: expects a (K, C, 1, 5) or (K, C, 5, 1) float32 weight");
  }
  const int64_t k = weight.size(0), c = weight.size(1);
  const torch::Tensor w = weight.contiguous().cpu();
  torch::Tensor u = torch::empty({kIn, k, c}, w.options());
  const float* wp = w.data_ptr<float>();
  float* up = u.data_ptr<float>();
  const Transforms& t = F45();
  for (int64_t kc = 0; kc < k * c; ++kc) {
    for (int j = 0; j < kIn; ++j) {
      float s = 0;
      for (int i = 0; i < kTaps; ++i) s += t.g[j][i] * wp[kc * kTaps + i];
      up[j * k * c + kc] = s;
    }
  }
  return u;
}

namespace {

// The geometry of one convolution: the tile columns of the products come in units, along W one
// image row (n, y) of `tiles` columns, along H one tile row (n, tile) of `w` columns.
struct Layout {
  int64_t n, c, h, w, k;
  bool along_w;
  int64_t tiles, units, per_unit, cols;  // cols: all units' columns
  // Floats between two planes of the transformed input: a cache line more than a plane, so that
  // the eight planes each unit writes do not share their address bits below the page size (with
  // the plain size, a multiple of 4 KiB here, they evict one another: RAFT at 368x496 1-2 % slower).
  int64_t v_plane;
};

Layout MakeLayout(const torch::Tensor& x, int64_t k, Winograd1dAxis axis) {
  Layout l{x.size(0), x.size(1), x.size(2), x.size(3), k, axis == Winograd1dAxis::kWidth, 0, 0, 0, 0, 0};
  l.tiles = ((l.along_w ? l.w : l.h) + kOut - 1) / kOut;
  l.units = l.along_w ? l.n * l.h : l.n * l.tiles;
  l.per_unit = l.along_w ? l.tiles : l.w;
  l.cols = l.units * l.per_unit;
  l.v_plane = l.c * l.cols + 16;
  return l;
}

// B^T d of channel `ch` of every unit: v[j][ch][column] (plane j of c x cols floats, l.v_plane
// apart). `buffer` holds kOut * (tiles + 1) floats.
void InputTransform(const Layout& l, const Transforms& t, const float* xp, int64_t ch, float* vp, float* buffer) {
  const int64_t plane = l.v_plane;
  for (int64_t unit = 0; unit < l.units; ++unit) {
    float* dst = vp + ch * l.cols + unit * l.per_unit;
    if (l.along_w) {
      // The row in 4 phases (phase r at t: x[4t + r - 2], zeros outside): tap i of every tile,
      // x[4t + i - 2], is phase i % 4 at t + i / 4, a contiguous run over t.
      const int64_t b = unit / l.h, y = unit % l.h;
      const float* src = xp + ((b * l.c + ch) * l.h + y) * l.w;
      for (int r = 0; r < kOut; ++r) {
        float* ph = buffer + r * (l.tiles + 1);
        for (int64_t tt = 0; tt <= l.tiles; ++tt) {
          const int64_t col = kOut * tt + r - 2;
          ph[tt] = col >= 0 && col < l.w ? src[col] : 0.f;
        }
      }
      for (int j = 0; j < kIn; ++j) {
        float* o = dst + j * plane;
        std::fill(o, o + l.tiles, 0.f);
        for (int i = 0; i < kIn; ++i) {
          const float f = t.bt[j][i];
          if (f == 0.f) continue;
          const float* ph = buffer + (i % kOut) * (l.tiles + 1) + i / kOut;
          for (int64_t tt = 0; tt < l.tiles; ++tt) o[tt] += f * ph[tt];
        }
      }
    } else {
      const int64_t b = unit / l.tiles, tile = unit % l.tiles;
      std::array<const float*, kIn> rows{};  // nullptr: a zero row of the padding
      for (int i = 0; i < kIn; ++i) {
        const int64_t y = kOut * tile - 2 + i;
        rows[i] = y >= 0 && y < l.h ? xp + ((b * l.c + ch) * l.h + y) * l.w : nullptr;
      }
      for (int j = 0; j < kIn; ++j) {
        float* o = dst + j * plane;
        std::fill(o, o + l.w, 0.f);
        for (int i = 0; i < kIn; ++i) {
          const float f = t.bt[j][i];
          if (rows[i] == nullptr || f == 0.f) continue;
          for (int64_t col = 0; col < l.w; ++col) o[col] += f * rows[i][col];
        }
      }
    }
  }
}

// A^T m + bias of output channel kk of every unit into the (N, K, H, W) output. `buffer` holds
// `tiles` floats.
void OutputTransform(const Layout& l, const Transforms& t, const float* mp, int64_t kk, float add, float* op,
                     float* buffer) {
  const int64_t plane = l.k * l.cols;
  for (int64_t unit = 0; unit < l.units; ++unit) {
    const float* src = mp + kk * l.cols + unit * l.per_unit;
    if (l.along_w) {
      const int64_t b = unit / l.h, y = unit % l.h;
      float* dst = op + ((b * l.k + kk) * l.h + y) * l.w;
      for (int o = 0; o < kOut; ++o) {  // output phase o: columns 4t + o, contiguous over t
        std::fill(buffer, buffer + l.tiles, 0.f);
        for (int j = 0; j < kIn; ++j) {
          const float f = t.at[o][j];
          if (f == 0.f) continue;
          const float* m_j = src + j * plane;
          for (int64_t tt = 0; tt < l.tiles; ++tt) buffer[tt] += f * m_j[tt];
        }
        for (int64_t tt = 0; tt < l.tiles && kOut * tt + o < l.w; ++tt) dst[kOut * tt + o] = buffer[tt] + add;
      }
    } else {
      const int64_t b = unit / l.tiles, tile = unit % l.tiles;
      for (int o = 0; o < kOut && kOut * tile + o < l.h; ++o) {
        float* dst = op + ((b * l.k + kk) * l.h + kOut * tile + o) * l.w;
        std::fill(dst, dst + l.w, 0.f);
        for (int j = 0; j < kIn; ++j) {
          const float f = t.at[o][j];
          if (f == 0.f) continue;
          const float* m_j = src + j * plane;
          for (int64_t col = 0; col < l.w; ++col) dst[col] += f * m_j[col];
        }
        for (int64_t col = 0; col < l.w; ++col) dst[col] += add;
      }
    }
  }
}

// fn(layout, transforms, scratch, i) for every i in [0, n), over all threads, each working from
// its own copies of the layout and the transforms and its own `scratch` floats (parallel.h): read
// through the caller's references, the input transform took 2.5x as long per channel on 2
// threads as on 1 (RAFT at 368x496).
template <typename Fn>
void OnEveryThread(int64_t n, const Layout& l, const Transforms& t, int64_t scratch, const Fn& fn) {
  at::parallel_for(0, n, 1, [&](int64_t begin, int64_t end) {
    const Layout lo = l;
    const Transforms tr = t;
    LineScratch<float> buffer(static_cast<size_t>(scratch));
    for (int64_t i = begin; i < end; ++i) fn(lo, tr, buffer.data(), i);
  });
}

}  // namespace

torch::Tensor Winograd1dConv(const torch::Tensor& input, const torch::Tensor& transformed_weights,
                             const torch::Tensor& bias, Winograd1dAxis axis) {
  const torch::Tensor x = input.contiguous();
  if (transformed_weights.size(2) != x.size(1)) throw std::invalid_argument("Winograd1dConv: channels do not match");
  const Layout l = MakeLayout(x, transformed_weights.size(1), axis);
  const Transforms& t = F45();
  const float* xp = x.data_ptr<float>();
  const torch::Tensor bias_c = bias.defined() ? bias.contiguous() : torch::Tensor();
  const float* bp = bias_c.defined() ? bias_c.data_ptr<float>() : nullptr;
  const int64_t buffer_size = kOut * (l.tiles + 1);

  // The three stages, each over all threads: the input transform by channel, the 8 products over
  // the channels as one batched product, m[j] = U[j] (K x C) x V[j] (C x columns), and the output
  // transform by output channel. All tensors come from the calling thread.
  torch::Tensor v = torch::empty({kIn * l.v_plane}, x.options()).as_strided({kIn, l.c, l.cols}, {l.v_plane, l.cols, 1});
  float* vp = v.data_ptr<float>();
  {
    RECORD_FUNCTION("fa::winograd_1d_input", std::vector<c10::IValue>());
    OnEveryThread(l.c, l, t, buffer_size, [xp, vp](const Layout& lo, const Transforms& tr, float* buffer, int64_t ch) {
      InputTransform(lo, tr, xp, ch, vp, buffer);
    });
  }
  const torch::Tensor m = Matmul(transformed_weights, v).contiguous();
  const float* mp = m.data_ptr<float>();
  torch::Tensor out = torch::empty({l.n, l.k, l.h, l.w}, x.options());
  float* op = out.data_ptr<float>();
  RECORD_FUNCTION("fa::winograd_1d_output", std::vector<c10::IValue>());
  OnEveryThread(l.k, l, t, buffer_size, [mp, bp, op](const Layout& lo, const Transforms& tr, float* buffer, int64_t kk) {
    OutputTransform(lo, tr, mp, kk, bp ? bp[kk] : 0.f, op, buffer);
  });
  return out;
}

}  // namespace fa::nets
