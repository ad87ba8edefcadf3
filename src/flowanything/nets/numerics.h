// Exact or fast numerics for inference.
//
// Exact: every operation rounds as the official PyTorch code's does, so the outputs are the
// official ones bit for bit (LibTorch's convolutions, the official order of operations). Fast:
// where it is faster, CPU inference may round differently, within the reference tolerances (1e-4
// px on the flows of ../shared/data/reference/; docs/networks.md): Winograd 3x3 convolutions where
// the CPU has them, and oneDNN's matrix products for 1x1 convolutions, Linear layers and the
// correlation volume, in builds with oneDNN (layers.h); the correlation's 1/sqrt(C) applied to fmap1
// rather than to the (HW)^2 volume when it is not a power of two (RAFT-small, corr.cc) in every
// build. GPU tensors, training, and any forward with autograd on, are always exact.
//
// The setting belongs to the calling thread. It is exact unless a FastNumericsScope(true) is
// open; Estimate, EstimateTiled and FlowEstimator open one unless their options ask for exact.
#pragma once

namespace fa::nets {

class FastNumericsScope {
 public:
  explicit FastNumericsScope(bool enabled);  // nests; the destructor restores the previous setting
  ~FastNumericsScope();
  FastNumericsScope(const FastNumericsScope&) = delete;
  FastNumericsScope& operator=(const FastNumericsScope&) = delete;

 private:
  bool previous_;
};

// True while a FastNumericsScope(true) is the innermost scope open on the calling thread.
bool FastNumerics();

}  // namespace fa::nets
