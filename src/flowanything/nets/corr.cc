#include "flowanything/nets/corr.h"

#include "flowanything/nets/layers.h"
#include "flowanything/nets/parallel.h"

#include <ATen/Parallel.h>
#include <ATen/record_function.h>
#include <ATen/core/ivalue.h>
#include <c10/core/GradMode.h>
#include <torch/autograd.h>
#include <torch/nn/functional/pooling.h>
#include <torch/nn/functional/upsampling.h>
#include <torch/nn/functional/vision.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>

namespace fa::nets {

namespace F = torch::nn::functional;

namespace {

torch::Tensor Half(const torch::Tensor& fmap, CorrPyramid pyramid) {
  if (pyramid == CorrPyramid::kDownsampleFmap2) {
    return F::interpolate(fmap, F::InterpolateFuncOptions()
                                    .scale_factor(std::vector<double>{0.5, 0.5})
                                    .mode(torch::kBilinear)
                                    .align_corners(false)
                                    .recompute_scale_factor(false));
  }
  return F::avg_pool2d(fmap, F::AvgPool2dFuncOptions(2).stride(2));
}

torch::Tensor InvSqrtDim(int64_t dim, const torch::Tensor& like) {
  // torch.sqrt(torch.tensor(dim).float()) as the official code divides by it
  return torch::sqrt(torch::scalar_tensor(dim, like.options().dtype(torch::kFloat32)));
}

// True when sqrt(dim) is a power of two (dim = 4^k: 256 for RAFT and SEA-RAFT): dividing by it is
// exact in floating point, so <f1 / s, f2> equals <f1, f2> / s bit for bit and the division can be
// made on fmap1 (H*W*C values) instead of on the volume ((H*W)^2 values).
bool ExactSqrtScale(int64_t dim) {
  for (int64_t s = 1; s * s <= dim; s *= 2)
    if (s * s == dim) return true;
  return false;
}

// The scaled all-pairs product fmap1^T fmap2 / sqrt(C) for (N, ..., C, P1) x (N, ..., C, P2). The
// division goes on fmap1 when that is exact, or when fast numerics allow a different rounding
// (numerics.h; CPU inference); else on the volume, as the official code divides.
torch::Tensor ScaledProduct(const torch::Tensor& a, const torch::Tensor& b, int64_t c) {
  if (ExactSqrtScale(c) || FastPathFor(a)) {
    return Matmul((a / InvSqrtDim(c, a)).transpose(-2, -1), b);  // oneDNN's under fast numerics
  }
  const auto corr = torch::matmul(a.transpose(-2, -1), b);
  return corr / InvSqrtDim(c, corr);
}

}  // namespace

CorrBlock::CorrBlock(const torch::Tensor& fmap1, const torch::Tensor& fmap2, int levels, int radius,
                     CorrPyramid pyramid, CorrImpl impl)
    : levels_(levels), radius_(radius), impl_(impl) {
  if (fmap1.dim() != 4 || fmap1.sizes() != fmap2.sizes()) {
    throw std::invalid_argument("CorrBlock: fmap1 and fmap2 must be (N, C, H, W) of the same shape");
  }
  n_ = fmap1.size(0);
  const int64_t c = fmap1.size(1);
  h_ = fmap1.size(2);
  w_ = fmap1.size(3);
  if (impl_ == CorrImpl::kAllPairs) {
    if (pyramid == CorrPyramid::kPoolVolume) {
      // RAFT: one volume, then pooled over fmap2's axes.
      auto f1 = fmap1.view({n_, c, h_ * w_});
      auto f2 = fmap2.view({n_, c, h_ * w_});
      auto corr = ScaledProduct(f1, f2, c).reshape({n_ * h_ * w_, 1, h_, w_});
      volumes_.push_back(corr);
      for (int l = 1; l < levels_; ++l) {
        corr = F::avg_pool2d(corr, F::AvgPool2dFuncOptions(2).stride(2));
        volumes_.push_back(corr);
      }
    } else {
      // SEA-RAFT: fmap1 against a shrinking fmap2.
      torch::Tensor f2l = fmap2;
      for (int l = 0; l < levels_; ++l) {
        const int64_t h2 = f2l.size(2), w2 = f2l.size(3);
        auto a = fmap1.view({n_, 1, c, h_ * w_});
        auto b = f2l.view({n_, 1, c, h2 * w2});
        auto corr = ScaledProduct(a, b, c);
        corr = corr.reshape({n_, 1, h_, w_, h2, w2}).permute({0, 2, 3, 1, 4, 5});
        volumes_.push_back(corr.reshape({n_ * h_ * w_, 1, h2, w2}));
        f2l = Half(f2l, pyramid);
      }
    }
  } else {
    fmap1_ = fmap1.flatten(2).transpose(1, 2).contiguous();  // (N, HW, C)
    torch::Tensor f2l = fmap2;
    for (int l = 0; l < levels_; ++l) {
      // Row table (N * (H_l * W_l + 1), C): each batch item's pixels, then one zero row that
      // taps outside the map read.
      const int64_t area = f2l.size(2) * f2l.size(3);
      fmap2_.push_back(torch::cat({f2l.flatten(2).transpose(1, 2), torch::zeros({n_, 1, c}, f2l.options())}, 1)
                           .reshape({n_ * (area + 1), c}));
      sizes_.push_back({f2l.size(2), f2l.size(3)});
      if (l + 1 < levels_) f2l = Half(f2l, pyramid);
    }
  }
}

torch::Tensor CorrBlock::operator()(const torch::Tensor& coords) const {
  if (coords.dim() != 4 || coords.size(0) != n_ || coords.size(1) != 2 || coords.size(2) != h_ ||
      coords.size(3) != w_) {
    throw std::invalid_argument("CorrBlock: coords must be (N, 2, H, W) matching the feature maps");
  }
  return impl_ == CorrImpl::kAllPairs ? LookupAllPairs(coords) : LookupOnDemand(coords);
}

namespace {

// Where the official sampler puts the tap at c + offset on an axis of n samples (n1 = n - 1): the
// sample below it and the weight of the one above. Normalised as bilinear_sampler does
// (2x / (n - 1) - 1), then un-normalised as ATen's grid_sample with align_corners
// ((g + 1) * ((n - 1) / 2), ComputeLocationBase::scaling_factor): the same float operations, so the
// same positions bit for bit.
struct TapPosition {
  int64_t below;
  float frac;
};
inline TapPosition PositionOf(float c, int64_t offset, float n1) {
  const float g = 2 * (c + static_cast<float>(offset)) / n1 - 1;
  const float i = (g + 1) * (n1 / 2);
  const float below = std::floor(i);
  return {static_cast<int64_t>(below), i - below};
}

// The 2r+1 taps of a window on one axis, centred at c: per tap the sample below it, the weight of
// the one above (frac) and of the one below (rest = 1 - frac); [lo, hi] the samples they touch.
struct AxisTaps {
  LineScratch<int64_t> below;  // per thread: written for every query (parallel.h)
  LineScratch<float> frac, rest;
  int64_t lo = 0, hi = 0;
  explicit AxisTaps(int64_t side) : below(side), frac(side), rest(side) {}
  void Place(float c, int64_t r, float n1) {
    lo = INT64_MAX;
    hi = INT64_MIN;
    for (size_t a = 0; a < below.size(); ++a) {
      const TapPosition t = PositionOf(c, static_cast<int64_t>(a) - r, n1);
      below[a] = t.below;
      frac[a] = t.frac;
      rest[a] = 1 - t.frac;
      lo = std::min(lo, t.below);
      hi = std::max(hi, t.below + 1);
    }
  }
};

// The window lookup of every level in one pass, without autograd: for each query pixel q and level
// l, the (2r+1)^2 bilinear samples of volume l (rows (N*H*W, 1, H_l, W_l)) at coords(q) / 2^l +
// (dx, dy), zeros outside, written straight into the (N, levels * (2r+1)^2, H, W) output. Bit for bit
// what the official bilinear_sampler gives: each position goes through the same float operations
// (normalised as 2x / (W - 1) - 1, then ATen's grid_sample un-normalisation (g + 1) * ((W - 1) / 2)),
// and the same weights and sum order as ATen's CPU kernel (ApplyGridSample, bilinear, zeros).
torch::Tensor FusedWindowLookup(const std::vector<torch::Tensor>& volumes, const torch::Tensor& coords_nchw,
                                int64_t r) {
  RECORD_FUNCTION("fa::window_lookup", std::vector<c10::IValue>());
  const int64_t n = coords_nchw.size(0), h = coords_nchw.size(2), w = coords_nchw.size(3), hw = h * w;
  const int64_t side = 2 * r + 1, win = side * side, levels = static_cast<int64_t>(volumes.size());
  const torch::Tensor coords = coords_nchw.contiguous();
  torch::Tensor out = torch::empty({n, levels * win, h, w}, coords.options());
  const float* cp = coords.data_ptr<float>();
  float* op = out.data_ptr<float>();
  // Per level, once: the data, its size (H_l, W_l) and W_l - 1, H_l - 1 as floats.
  std::vector<const float*> vp;
  std::vector<int64_t> hls, wls;
  std::vector<float> wm1s, hm1s;
  for (const auto& v : volumes) {
    vp.push_back(v.data_ptr<float>());
    hls.push_back(v.size(2));
    wls.push_back(v.size(3));
    wm1s.push_back(static_cast<float>(v.size(3) - 1));
    hm1s.push_back(static_cast<float>(v.size(2) - 1));
  }
  at::parallel_for(0, n * hw, 16, [&](int64_t begin, int64_t end) {
    AxisTaps tx(side), ty(side);
    for (int64_t q = begin; q < end; ++q) {
      const int64_t b = q / hw, p = q % hw;
      const float x = cp[(b * 2) * hw + p], y = cp[(b * 2 + 1) * hw + p];
      float* o = op + b * levels * win * hw + p;
      for (int64_t l = 0; l < levels; ++l) {
        const int64_t hl = hls[l], wl = wls[l];
        const float* v = vp[l] + q * hl * wl;
        const float scale = static_cast<float>(int64_t{1} << l);
        tx.Place(x / scale, r, wm1s[l]);
        ty.Place(y / scale, r, hm1s[l]);
        for (int64_t a = 0; a < side; ++a) {
          const int64_t x0 = tx.below[a];
          const float wx = tx.frac[a], ex = tx.rest[a];  // distances to the west and east taps
          const bool in_w = x0 >= 0 && x0 < wl, in_e = x0 + 1 >= 0 && x0 + 1 < wl;
          for (int64_t d = 0; d < side; ++d) {
            const int64_t y0 = ty.below[d];
            const float ny = ty.frac[d], sy = ty.rest[d];
            const bool in_n = y0 >= 0 && y0 < hl, in_s = y0 + 1 >= 0 && y0 + 1 < hl;
            // Masked corners read 0, as mask_gather. ATen's vectorised kernels are built with FMA
            // contraction: nw*v, then + ne*v, + sw*v, + se*v each fused (bit for bit on x86-64;
            // where ATen runs its unvectorised kernel the sums differ by float rounding).
            const float nw = in_w && in_n ? v[y0 * wl + x0] : 0.f, ne = in_e && in_n ? v[y0 * wl + x0 + 1] : 0.f;
            const float sw = in_w && in_s ? v[(y0 + 1) * wl + x0] : 0.f;
            const float se = in_e && in_s ? v[(y0 + 1) * wl + x0 + 1] : 0.f;
            o[(l * win + a * side + d) * hw] =
                std::fma(se, ny * wx, std::fma(sw, ny * ex, std::fma(ne, sy * wx, nw * (sy * ex))));
          }
        }
      }
    }
  });
  return out;
}

// The gradient of FusedWindowLookup for volume l, added into sums[l] (rows (N*H*W, 1, H_l, W_l),
// contiguous): each sample's four corners get grad * their bilinear weight, the weights and masks
// computed as the forward's. Per query row q, its window's contributions are summed in a local
// buffer first (tap by tap: north-west, north-east, south-west, south-east) and then added to the
// row, so each call adds one gradient tensor to the sum, as autograd's accumulation of separate
// grid_sample gradients does. Rows are disjoint, so the loop over them runs in parallel without
// atomics and the result does not depend on the thread count.
void AddWindowLookupGradient(const std::vector<torch::Tensor>& sums, const torch::Tensor& coords_nchw,
                             const torch::Tensor& grad_nchw, int64_t r) {
  const int64_t n = coords_nchw.size(0), h = coords_nchw.size(2), w = coords_nchw.size(3), hw = h * w;
  const int64_t side = 2 * r + 1, win = side * side, levels = static_cast<int64_t>(sums.size());
  const torch::Tensor coords = coords_nchw.contiguous(), grad = grad_nchw.contiguous();
  const float* cp = coords.data_ptr<float>();
  const float* gp = grad.data_ptr<float>();
  std::vector<float*> sp;
  for (const auto& s : sums) sp.push_back(s.data_ptr<float>());
  at::parallel_for(0, n * hw, 16, [&](int64_t begin, int64_t end) {
    AxisTaps tx(side), ty(side);  // the forward's positions
    LineScratch<float> local;
    for (int64_t q = begin; q < end; ++q) {
      const int64_t b = q / hw, p = q % hw;
      const float x = cp[(b * 2) * hw + p], y = cp[(b * 2 + 1) * hw + p];
      const float* g = gp + b * levels * win * hw + p;
      for (int64_t l = 0; l < levels; ++l) {
        const int64_t hl = sums[l].size(2), wl = sums[l].size(3);
        const float scale = static_cast<float>(int64_t{1} << l);
        tx.Place(x / scale, r, static_cast<float>(wl - 1));
        ty.Place(y / scale, r, static_cast<float>(hl - 1));
        const int64_t xmin = std::max<int64_t>(tx.lo, 0), xmax = std::min<int64_t>(tx.hi, wl - 1);
        const int64_t ymin = std::max<int64_t>(ty.lo, 0), ymax = std::min<int64_t>(ty.hi, hl - 1);
        if (xmin > xmax || ymin > ymax) continue;  // the whole window lies outside the map
        const int64_t bw = xmax - xmin + 1, bh = ymax - ymin + 1;
        local.assign(static_cast<size_t>(bw * bh), 0.f);
        const auto add = [&](int64_t yy, int64_t xx, float value) {
          if (xx >= xmin && xx <= xmax && yy >= ymin && yy <= ymax) local[(yy - ymin) * bw + (xx - xmin)] += value;
        };
        for (int64_t a = 0; a < side; ++a) {
          for (int64_t d = 0; d < side; ++d) {
            const float gv = g[(l * win + a * side + d) * hw];
            const int64_t x0 = tx.below[a], y0 = ty.below[d];
            const float wx = tx.frac[a], ex = tx.rest[a], ny = ty.frac[d], sy = ty.rest[d];
            add(y0, x0, gv * (sy * ex));
            add(y0, x0 + 1, gv * (sy * wx));
            add(y0 + 1, x0, gv * (ny * ex));
            add(y0 + 1, x0 + 1, gv * (ny * wx));
          }
        }
        float* row = sp[l] + q * hl * wl;
        for (int64_t yy = 0; yy < bh; ++yy) {
          float* dst = row + (ymin + yy) * wl + xmin;
          const float* src = local.data() + yy * bw;
          for (int64_t xx = 0; xx < bw; ++xx) dst[xx] += src[xx];
        }
      }
    }
  });
}

}  // namespace

// The volumes' gradients of one CorrBlock in training, summed over all its lookups (one per
// iteration) in place. Autograd would give each lookup a fresh zero-filled gradient of every
// level's volume, (N*H*W)^2 / 4^l values, and add them up out of place; this keeps one sum per
// level. A lookup's backward that finds no sums under way starts them and hands them to autograd
// as the volumes' gradients; the later ones add into those same tensors and hand out nothing.
// Autograd runs every lookup's backward before the volumes' own backward (which depends on all of
// them) reads the sums, and it holds the sums until then: once they are held by this struct alone
// (use count 1) they have been read, and the next lookup backward (of another backward pass over a
// retained graph) starts new ones.
struct LookupGradients {
  std::mutex mutex;
  std::vector<torch::Tensor> sums;  // per level
};

namespace {

struct LookupGradientsCapsule : torch::CustomClassHolder {
  std::shared_ptr<LookupGradients> gradients;
};

// FusedWindowLookup as an autograd function of the volumes (coords carry no gradient).
class WindowLookupFunction : public torch::autograd::Function<WindowLookupFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& coords,
                               at::TensorList volumes, std::shared_ptr<LookupGradients> gradients, int64_t r) {
    std::vector<torch::Tensor> vs(volumes.begin(), volumes.end());
    torch::Tensor out = FusedWindowLookup(vs, coords, r);
    std::vector<int64_t> shapes;
    for (const auto& v : vs) shapes.insert(shapes.end(), v.sizes().begin(), v.sizes().end());
    ctx->saved_data["coords"] = coords;
    ctx->saved_data["shapes"] = shapes;
    ctx->saved_data["r"] = r;
    auto capsule = c10::make_intrusive<LookupGradientsCapsule>();
    capsule->gradients = gradients;
    ctx->saved_data["gradients"] = c10::IValue::make_capsule(capsule);
    return out;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad_outputs) {
    const torch::Tensor coords = ctx->saved_data["coords"].toTensor();
    const std::vector<int64_t> shapes = ctx->saved_data["shapes"].toIntVector();
    const int64_t r = ctx->saved_data["r"].toInt();
    const auto gradients =
        c10::static_intrusive_pointer_cast<LookupGradientsCapsule>(ctx->saved_data["gradients"].toCapsule())->gradients;
    const size_t levels = shapes.size() / 4;
    std::lock_guard<std::mutex> lock(gradients->mutex);
    auto& sums = gradients->sums;
    const bool first = sums.empty() || std::any_of(sums.begin(), sums.end(), [](const torch::Tensor& t) { return t.use_count() == 1; });
    if (first) {
      sums.clear();
      for (size_t l = 0; l < levels; ++l) sums.push_back(torch::zeros(at::IntArrayRef(shapes).slice(4 * l, 4), coords.options()));
    }
    if (grad_outputs[0].defined()) AddWindowLookupGradient(sums, coords, grad_outputs[0], r);
    torch::autograd::variable_list grads(1 + levels + 2);  // coords, each volume, gradients, r
    if (first) {
      for (size_t l = 0; l < levels; ++l) grads[1 + l] = sums[l];
    }
    return grads;
  }
};

}  // namespace

torch::Tensor CorrBlock::LookupAllPairs(const torch::Tensor& coords_nchw) const {
  const int64_t r = radius_;
  // On contiguous float32 CPU tensors with finite positions whose coords carry no gradient: the
  // fused lookup. Otherwise (GPU tensors, gradients that reach the coords) grid_sample per level,
  // as the official code.
  const bool grad_mode = c10::GradMode::is_enabled();
  const bool volume_grad = grad_mode && volumes_[0].requires_grad(), coords_grad = grad_mode && coords_nchw.requires_grad();
  const bool fusable = volumes_[0].scalar_type() == torch::kFloat32 && volumes_[0].device().is_cpu() &&
                       coords_nchw.scalar_type() == torch::kFloat32 && coords_nchw.device().is_cpu() &&
                       volumes_.back().size(-1) > 1 && volumes_.back().size(-2) > 1 &&
                       std::all_of(volumes_.begin(), volumes_.end(), [](const torch::Tensor& v) { return v.is_contiguous(); }) &&
                       torch::isfinite(coords_nchw).all().item<bool>() && coords_nchw.abs().max().item<float>() < 1e6f;
  if (fusable && !coords_grad) {
    if (!volume_grad) return FusedWindowLookup(volumes_, coords_nchw, r);
    // Training (the gradient reaches the volumes, not the detached coords): the same lookup, with
    // its gradient summed in place over the iterations (WindowLookupFunction).
    if (!gradients_) gradients_ = std::make_shared<LookupGradients>();
    return WindowLookupFunction::apply(coords_nchw, at::TensorList(volumes_), gradients_, r);
  }
  const auto coords = coords_nchw.permute({0, 2, 3, 1});
  const int64_t batch = coords.size(0), h1 = coords.size(1), w1 = coords.size(2);
  const auto opts = coords.options();
  // Window offsets: delta[a][b] = (-r + a, -r + b) added to (x, y), so a moves x.
  const auto d = torch::linspace(-r, r, 2 * r + 1, opts);
  const auto mesh = torch::meshgrid({d, d}, "ij");
  const auto delta = torch::stack({mesh[0], mesh[1]}, -1).view({1, 2 * r + 1, 2 * r + 1, 2});
  std::vector<torch::Tensor> out;
  for (int l = 0; l < levels_; ++l) {
    const auto& corr = volumes_[l];
    const auto centroid = coords.reshape({batch * h1 * w1, 1, 1, 2}) / static_cast<int64_t>(1 << l);
    const auto pos = centroid + delta;
    // bilinear_sampler: pixel coordinates normalised by (W-1), (H-1); align_corners=True, zeros.
    const int64_t hh = corr.size(-2), ww = corr.size(-1);
    auto xy = pos.split({1, 1}, -1);
    auto xg = 2 * xy[0] / (ww - 1) - 1;
    auto yg = 2 * xy[1] / (hh - 1) - 1;
    auto grid = torch::cat({xg, yg}, -1);
    auto sampled = F::grid_sample(corr, grid, F::GridSampleFuncOptions().align_corners(true));
    out.push_back(sampled.view({batch, h1, w1, -1}));
  }
  return torch::cat(out, -1).permute({0, 3, 1, 2}).contiguous().to(torch::kFloat32);
}

namespace {

// v[q][t] = <f1[q], table[idx[q][t]]> for q < rows, t < taps: f1 (rows, C), idx (rows, taps) int64,
// table (R, C). A direct loop that never materialises the gathered (rows, taps, C) block.
torch::Tensor TapDots(const torch::Tensor& f1, const torch::Tensor& table, const torch::Tensor& idx) {
  const int64_t rows = idx.size(0), taps = idx.size(1), c = f1.size(1);
  torch::Tensor out = torch::empty({rows, taps}, f1.options());
  const float* fp = f1.data_ptr<float>();
  const float* tp = table.data_ptr<float>();
  const int64_t* ip = idx.data_ptr<int64_t>();
  float* op = out.data_ptr<float>();
  at::parallel_for(0, rows, 64, [&](int64_t begin, int64_t end) {
    for (int64_t q = begin; q < end; ++q) {
      const float* a = fp + q * c;
      for (int64_t t = 0; t < taps; ++t) {
        const float* b = tp + ip[q * taps + t] * c;
        float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};  // 8 lanes: lets the compiler vectorise
        int64_t ch = 0;
        for (; ch + 8 <= c; ch += 8) {
          for (int j = 0; j < 8; ++j) acc[j] += a[ch + j] * b[ch + j];
        }
        float sum = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
        for (; ch < c; ++ch) sum += a[ch] * b[ch];
        op[q * taps + t] = sum;
      }
    }
  });
  return out;
}

}  // namespace

torch::Tensor CorrBlock::LookupOnDemand(const torch::Tensor& coords_nchw) const {
  const int64_t r = radius_;
  const int64_t k = 2 * r + 2;  // integer taps per axis under a (2r+1)-wide window plus 1
  const int64_t n = n_, p_total = h_ * w_;
  const int64_t c = fmap1_.size(2);
  const auto coords = coords_nchw.permute({0, 2, 3, 1}).reshape({n, p_total, 2});
  const auto inv = InvSqrtDim(c, fmap1_);
  // With autograd (training) the dot products use differentiable gathers, in chunks that keep
  // the gathered (chunk, k*k, C) block near 32 MB; without it a direct loop (much faster).
  const bool differentiable = c10::GradMode::is_enabled() &&
                              (fmap1_.requires_grad() || fmap2_[0].requires_grad() || coords.requires_grad());
  const bool fast = !differentiable && fmap1_.scalar_type() == torch::kFloat32 && fmap1_.device().is_cpu();
  const int64_t chunk = fast ? p_total : std::max<int64_t>(1, (int64_t{8} << 20) / (k * k * c));
  const auto taps = torch::arange(k, coords.options()) - static_cast<double>(r);
  std::vector<torch::Tensor> levels_out;
  for (int l = 0; l < levels_; ++l) {
    const auto& table = fmap2_[l];
    const int64_t hl = sizes_[l][0], wl = sizes_[l][1], area = hl * wl;
    auto cl = coords / static_cast<int64_t>(1 << l);
    // Non-finite positions read zeros (they are far outside after this).
    cl = torch::nan_to_num(cl, -1e6, -1e6, -1e6).clamp(-1e6, 1e6);
    std::vector<torch::Tensor> chunks;
    for (int64_t p0 = 0; p0 < p_total; p0 += chunk) {
      const int64_t pc = std::min(chunk, p_total - p0);
      auto cc = cl.narrow(1, p0, pc);
      auto x = cc.select(2, 0), y = cc.select(2, 1);  // (N, pc)
      auto x0 = torch::floor(x), y0 = torch::floor(y);
      auto fx = (x - x0).view({n, pc, 1, 1});
      auto fy = (y - y0).view({n, pc, 1, 1});
      auto xs = x0.unsqueeze(-1) + taps;  // (N, pc, k)
      auto ys = y0.unsqueeze(-1) + taps;
      auto vx = (xs >= 0) & (xs <= wl - 1);
      auto vy = (ys >= 0) & (ys <= hl - 1);
      auto xi = xs.clamp(0, wl - 1).to(torch::kLong);
      auto yi = ys.clamp(0, hl - 1).to(torch::kLong);
      // (N, pc, k[x], k[y]) row indices; x-tap major like the output channels.
      auto lin = yi.unsqueeze(2) * wl + xi.unsqueeze(3);
      auto valid = vx.unsqueeze(3) & vy.unsqueeze(2);
      lin = torch::where(valid, lin, torch::full_like(lin, area));
      lin = lin + (torch::arange(n, lin.options()) * (area + 1)).view({n, 1, 1, 1});
      torch::Tensor v;
      if (fast) {
        v = TapDots(fmap1_.narrow(1, p0, pc).reshape({n * pc, c}).contiguous(), table,
                    lin.reshape({n * pc, k * k}).contiguous());
      } else {
        auto g = table.index_select(0, lin.flatten()).view({n, pc, k * k, c});
        v = torch::matmul(g, fmap1_.narrow(1, p0, pc).unsqueeze(-1));
      }
      v = v.view({n, pc, k, k}) / inv;
      auto lo = v.narrow(2, 0, k - 1), hi = v.narrow(2, 1, k - 1);
      auto out = (1 - fx) * (1 - fy) * lo.narrow(3, 0, k - 1) + fx * (1 - fy) * hi.narrow(3, 0, k - 1) +
                 (1 - fx) * fy * lo.narrow(3, 1, k - 1) + fx * fy * hi.narrow(3, 1, k - 1);
      chunks.push_back(out.reshape({n, pc, (k - 1) * (k - 1)}));
    }
    levels_out.push_back(torch::cat(chunks, 1));
  }
  return torch::cat(levels_out, -1).view({n, h_, w_, -1}).permute({0, 3, 1, 2}).contiguous();
}

}  // namespace fa::nets
