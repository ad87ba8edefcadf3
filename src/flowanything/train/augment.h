#pragma once
// Augmentation exactly as the official trainers (RAFT core/utils/augmentor.py, SEA-RAFT's copy):
// FlowAugmentor for dense GT, SparseFlowAugmentor for KITTI / HD1K; colour -> eraser -> spatial.
// Parameters and order: ../shared/TRAINING.md §1.7 and §2.6. Pure functions of the sample and the
// generator: the same seed gives the same output on every machine and thread count.
#include <opencv2/core.hpp>

#include "flowanything/train/flow_datasets.h"
#include "flowanything/util/rng.h"

namespace fa::train {

struct AugmentOptions {
  int crop_h = 368, crop_w = 496;  // output size (every sample of a batch has it)
  double min_scale = -0.2;         // log2 scale range: s = 2^U(min_scale, max_scale)
  double max_scale = 0.5;
  bool do_flip = true;             // horizontal p 0.5 (dense also vertical p 0.1)
  bool enabled = true;             // false: no colour, eraser, scale or flip; only the crop
                                   // (centre crop, or zero padding when smaller) for checks
  // Dense (FlowAugmentor) probabilities, as the official code.
  double spatial_prob = 0.8, stretch_prob = 0.8, max_stretch = 0.2;
  double h_flip_prob = 0.5, v_flip_prob = 0.1;
  double asymmetric_color_prob = 0.2, eraser_prob = 0.5;
  bool color_jitter = true;        // false: no colour jitter (geometric checks; not an official switch)
  void Check() const;  // OptionError("crop", ...) etc.
};

// The official per-dataset scale ranges (TRAINING.md §1.6 / §2.5) for a spec kind and the crop:
// chairs -0.1..1.0, things -0.4..0.8, sintel -0.2..0.6, kitti -0.3..0.5 (fine-tune -0.2..0.4),
// hd1k -0.5..0.2, spring (SEA-RAFT scale -1) -1..-0.8; fa: -0.2..0.5 (documented choice).
AugmentOptions DefaultAugmentFor(const std::string& kind, int crop_h, int crop_w);

// An augmented sample at exactly crop_h x crop_w.
struct TrainSample {
  cv::Mat3b img1, img2;  // RGB
  cv::Mat2f flow;
  cv::Mat1f valid;       // 0/1
};

// Dense or sparse by `raw.sparse`. Images smaller than the crop are scaled up (dense: the scale's
// lower bound) or zero-padded (sparse, as SEA-RAFT) so that the crop always fits.
TrainSample Augment(const RawSample& raw, const AugmentOptions& options, Rng& rng);

}  // namespace fa::train
