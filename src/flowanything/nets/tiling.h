// Tiled inference as FlowFormer++'s official evaluation does it (evaluate_FlowFormer_tile.py:
// validate_sintel, validate_kitti, create_{sintel,kitti}_submission): the network runs on
// overlapping tiles of the training size and the tile flows are blended with Gaussian weights.
//
//   - Tile origins (compute_grid_indices): rows 0, s, 2s, ... < H with s = tile_h - min_overlap,
//     the last one moved to H - tile_h so that the last tile is flush with the border; the same
//     for columns. The official list can name a tile twice (e.g. H == tile_h gives rows [0, 0]);
//     each distinct tile is evaluated once here, which changes the blend only by float rounding of
//     the sums (the duplicates have identical flows and weights). With three or more tiles per axis
//     a start can lie past H - tile_h (the official slice would then be cut short); it is clamped
//     to H - tile_h. Neither case changes the official Sintel/KITTI grids.
//   - Weights (compute_weight): per tile pixel (i, j), with u = i / tile_h - 0.5, v = j / tile_w -
//     0.5 and d = sqrt(u^2 + v^2) / sigma: w = exp(-d^2 / 2) / (sigma sqrt(2 pi)); sigma = 0.05 in
//     every official entry point.
//   - Blend: sum_k pad(flow_k * w_k) / sum_k pad(w_k).
//   - Inputs lower (narrower) than a tile are zero-padded at the bottom (right) to the tile size
//     first and the result is cropped back: the official `kitti432` / `kitti376` InputPadder modes
//     pad the height with zeros (F.pad constant 0, not replicate); padding the width is our
//     extension for small images (the official data are always at least 960 px wide).
//
// Deviation: the weights and the blend are computed in float64. The official code uses float32,
// where the corner weights (down to ~3e-43) are subnormal, so that flow * w / w there is off by up
// to ~1e-3 relative; in float64 a single tile reproduces the untiled flow exactly.
#pragma once

#include <torch/types.h>

#include <cstdint>
#include <functional>
#include <vector>

#include "flowanything/nets/flow_net.h"

namespace fa::nets {

struct TileOptions {
  int tile_h = 432;       // tile height (TRAIN_SIZE[0]; validate_kitti uses 376); a multiple of 8
  int tile_w = 960;       // tile width (TRAIN_SIZE[1]; validate_kitti uses 720); a multiple of 8
  int min_overlap = 20;   // compute_grid_indices: minimum overlap of neighbouring tiles, px
  double sigma = 0.05;    // compute_weight: Gaussian sigma in units of the tile size
};

struct TileOrigin {
  int64_t y = 0, x = 0;  // top-left corner of the tile in the (padded) image
};

// compute_grid_indices for an image of height x width (each >= the tile side; pad first), row-major
// (all columns of the first row first), duplicates removed. std::invalid_argument for bad sizes.
std::vector<TileOrigin> TileGrid(int64_t height, int64_t width, const TileOptions& options = {});

// compute_weight's per-tile weights, (tile_h, tile_w) float64.
torch::Tensor TileWeights(const TileOptions& options = {});

// Returns the (N, 2, tile_h, tile_w) flow of one tile pair; `origin` says where the tile lies in
// the padded image.
using TileFlowFn =
    std::function<torch::Tensor(const torch::Tensor& tile1, const torch::Tensor& tile2, const TileOrigin& origin)>;

// Pads (zeros, bottom/right) to at least one tile, runs `tile_flow` on every tile of TileGrid and
// blends the results; returns (N, 2, H, W) float32 for (N, C, H, W) inputs.
torch::Tensor BlendTiles(const torch::Tensor& image1, const torch::Tensor& image2, const TileOptions& options,
                         const TileFlowFn& tile_flow);

// The official tiled evaluation with a network: eval mode, no grad, net.Forward on each tile
// (`estimate.iters`, `estimate.corr` and `estimate.threads` apply; padding and scale options do
// not: tiles are multiples of 8). Inputs (N, 3, H, W) or (3, H, W) RGB 0..255. Returns flow =
// flow_predictions[0] = the blended (N, 2, H, W) flow; flow_low and info are left undefined.
FlowOutput EstimateTiled(FlowNet& net, const torch::Tensor& image1, const torch::Tensor& image2,
                         const TileOptions& options = {}, const EstimateOptions& estimate = {});

}  // namespace fa::nets
