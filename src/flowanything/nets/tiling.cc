#include "flowanything/nets/tiling.h"

#include "flowanything/nets/numerics.h"

#include <torch/nn/functional/padding.h>
#include <torch/utils.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace fa::nets {

namespace F = torch::nn::functional;

namespace {

void CheckOptions(const TileOptions& o) {
  if (o.tile_h <= 0 || o.tile_w <= 0 || o.tile_h % 8 != 0 || o.tile_w % 8 != 0) {
    throw std::invalid_argument("TileOptions: tile sides must be positive multiples of 8 (got " +
                                std::to_string(o.tile_h) + "x" + std::to_string(o.tile_w) + ")");
  }
  if (o.min_overlap < 0 || o.min_overlap >= o.tile_h || o.min_overlap >= o.tile_w) {
    throw std::invalid_argument("TileOptions: min_overlap must be >= 0 and smaller than both tile sides");
  }
  if (!(o.sigma > 0)) throw std::invalid_argument("TileOptions: sigma must be > 0");
}

// One axis of compute_grid_indices: range(0, size, tile - overlap) with the last entry moved flush
// with the border; duplicates dropped (order kept). Entries past size - tile (only possible with
// three or more tiles per axis, never at the official sizes, where the official slice would be cut
// short) are clamped to size - tile.
std::vector<int64_t> Starts(int64_t size, int64_t tile, int64_t overlap) {
  std::vector<int64_t> s;
  for (int64_t v = 0; v < size; v += tile - overlap) s.push_back(v);
  s.back() = size - tile;
  std::vector<int64_t> out;
  for (int64_t v : s) {
    v = std::min(v, size - tile);
    if (std::find(out.begin(), out.end(), v) == out.end()) out.push_back(v);
  }
  return out;
}

torch::Tensor AsBatch(const torch::Tensor& img, const char* which) {
  torch::Tensor t = img;
  if (t.dim() == 3) t = t.unsqueeze(0);
  if (t.dim() != 4) throw std::invalid_argument(std::string("tiling: ") + which + " must be (N, C, H, W) or (C, H, W)");
  return t;
}

}  // namespace

std::vector<TileOrigin> TileGrid(int64_t height, int64_t width, const TileOptions& options) {
  CheckOptions(options);
  if (height < options.tile_h || width < options.tile_w) {
    throw std::invalid_argument("TileGrid: image " + std::to_string(height) + "x" + std::to_string(width) +
                                " is smaller than the tile " + std::to_string(options.tile_h) + "x" +
                                std::to_string(options.tile_w) + " (pad it first)");
  }
  std::vector<TileOrigin> grid;
  for (int64_t y : Starts(height, options.tile_h, options.min_overlap)) {
    for (int64_t x : Starts(width, options.tile_w, options.min_overlap)) grid.push_back({y, x});
  }
  return grid;
}

torch::Tensor TileWeights(const TileOptions& options) {
  CheckOptions(options);
  const auto o = torch::TensorOptions().dtype(torch::kFloat64);
  const auto u = torch::arange(options.tile_h, o).div(static_cast<double>(options.tile_h)).sub(0.5).view({-1, 1});
  const auto v = torch::arange(options.tile_w, o).div(static_cast<double>(options.tile_w)).sub(0.5).view({1, -1});
  const auto d = (u * u + v * v).sqrt() / options.sigma;
  const double denorm = 1.0 / (options.sigma * std::sqrt(2 * M_PI));
  return denorm * torch::exp(-0.5 * d * d);
}

torch::Tensor BlendTiles(const torch::Tensor& image1_in, const torch::Tensor& image2_in, const TileOptions& options,
                         const TileFlowFn& tile_flow) {
  CheckOptions(options);
  torch::Tensor im1 = AsBatch(image1_in, "image1"), im2 = AsBatch(image2_in, "image2");
  if (im1.sizes() != im2.sizes()) throw std::invalid_argument("tiling: the two images differ in size");
  const int64_t n = im1.size(0), h = im1.size(2), w = im1.size(3);
  const int64_t th = options.tile_h, tw = options.tile_w;
  // kitti432-style zero padding (bottom; right as our extension) up to one tile.
  const int64_t pb = std::max<int64_t>(0, th - h), pr = std::max<int64_t>(0, tw - w);
  if (pb > 0 || pr > 0) {
    const auto pad = F::PadFuncOptions({0, pr, 0, pb}).mode(torch::kConstant).value(0.0);
    im1 = F::pad(im1, pad);
    im2 = F::pad(im2, pad);
  }
  const int64_t hp = h + pb, wp = w + pr;
  const torch::Tensor weights = TileWeights(options).to(im1.device());
  const auto dopt = torch::TensorOptions().dtype(torch::kFloat64).device(im1.device());
  torch::Tensor acc = torch::zeros({n, 2, hp, wp}, dopt);
  torch::Tensor count = torch::zeros({hp, wp}, dopt);
  for (const TileOrigin& t : TileGrid(hp, wp, options)) {
    const torch::Tensor t1 = im1.slice(2, t.y, t.y + th).slice(3, t.x, t.x + tw);
    const torch::Tensor t2 = im2.slice(2, t.y, t.y + th).slice(3, t.x, t.x + tw);
    const torch::Tensor flow = tile_flow(t1, t2, t);
    if (flow.dim() != 4 || flow.size(0) != n || flow.size(1) != 2 || flow.size(2) != th || flow.size(3) != tw) {
      throw std::runtime_error("tiling: the tile callback must return (N, 2, tile_h, tile_w) flow");
    }
    acc.slice(2, t.y, t.y + th).slice(3, t.x, t.x + tw) += flow.detach().to(torch::kFloat64) * weights;
    count.slice(0, t.y, t.y + th).slice(1, t.x, t.x + tw) += weights;
  }
  return (acc / count).slice(2, 0, h).slice(3, 0, w).to(torch::kFloat32).contiguous();
}

FlowOutput EstimateTiled(FlowNet& net, const torch::Tensor& image1, const torch::Tensor& image2,
                         const TileOptions& options, const EstimateOptions& estimate) {
  if (estimate.threads > 0) torch::set_num_threads(estimate.threads);
  torch::NoGradGuard no_grad;
  const FastNumericsScope numerics(!estimate.exact);
  net.eval();
  CheckOptions(options);
  net.ValidateInputSize(options.tile_h, options.tile_w);
  ForwardOptions fo;
  fo.iters = estimate.iters;
  fo.corr = estimate.corr;
  const torch::Tensor im1 = AsBatch(image1, "image1").to(torch::kFloat32);
  const torch::Tensor im2 = AsBatch(image2, "image2").to(torch::kFloat32);
  if (im1.size(1) != 3) throw std::invalid_argument("EstimateTiled: images must be RGB (N, 3, H, W)");
  const auto params = net.parameters();
  const torch::Device device = params.empty() ? torch::Device(torch::kCPU) : params.front().device();
  FlowOutput out;  // tiles go to the net's device; the blend stays on the CPU (float64)
  out.flow = BlendTiles(im1, im2, options, [&](const torch::Tensor& t1, const torch::Tensor& t2, const TileOrigin&) {
    return net.Forward(t1.contiguous().to(device), t2.contiguous().to(device), fo).flow.to(torch::kCPU);
  });
  out.flow_predictions = {out.flow};
  return out;
}

}  // namespace fa::nets
