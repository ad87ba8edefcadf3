// FlowFormer++ (Shi et al., CVPR 2023) as XiaoyuShi97/FlowFormerPlusPlus builds it for its
// evaluation: configs/submissions.py, `transformer = "percostformer3"` with the GMA update block
// (`gma = "GMA"`; configs/sintel.py's "GMA-SK" is a different block that the official evaluation
// never builds). Parameter and buffer names and shapes are those of the official state dict without
// the DataParallel "module." prefix: 415 entries (414 parameters and the int64 buffer
// memory_decoder.att.pos_emb.rel_ind), 16,152,338 parameters, no aliases, no BatchNorm. The
// never-used tensors (memory_decoder.pretrain_head, the backbones' svt.norm, GMA's pos_emb) are
// registered so that strict loading of the official checkpoints works.
//
// Forward(image1, image2) reproduces FlowFormer.forward: the twins_svt_large backbone (timm 0.4.12,
// stages 0-1) as context encoder on image1 and as feature encoder on both images, the unscaled
// all-pairs cost volume, the cost perceiver encoder (8 latent tokens per source pixel), and 12
// decoder iterations (9x9 cost lookup, cross-attention to the cost memory, GMA update, convex x8
// upsampling). Train and eval mode compute the same (no BatchNorm, dropout/droppath 0).
#pragma once

#include <memory>

#include "flowanything/nets/flow_net.h"

namespace fa::nets {

// The cfg.percostformer3 values the official configs set (submissions/things/kitti/default.py are
// identical here). Only these values are verified; the widths are used as given, the structure
// (three stride-2 convolutions in the cost patch embedding, one cost head, twins stages 0-1) is fixed.
struct FlowFormerConfig {
  int decoder_depth = 12;          // decoder iterations (the official forward takes no `iters`)
  int cost_latent_token_num = 8;   // latent tokens summarising each source pixel's cost map
  int cost_latent_dim = 128;       // width of the latent tokens (cost memory)
  int cost_latent_input_dim = 64;  // cost patch embedding width (+ 64 position channels -> 128)
  int query_latent_dim = 64;       // decoder query width (cost_global channels)
  int encoder_latent_dim = 256;    // twins stage-1 width: context / feature channels
  int encoder_depth = 3;           // [self-attention, vertical attention] pairs in the cost encoder
  int vert_c_dim = 64;             // context channels concatenated to q/k of the vertical attention
  int gt_r = 15;                   // pretrain_head outputs gt_r^2 channels (MAE pretraining; unused)
  // CorrImpl::kOnDemand: source pixels per chunk of the cost encoder's per-pixel stage (cost maps,
  // patch embedding, latent cross-attention) and of the decoder's lookups; >= 1. Those then need
  // memory in proportion to the chunk.
  int on_demand_chunk = 1024;
  // The attentions over a whole image (the twins global sub-sampled attention, the cost encoder's
  // vertical global attention, GMA's) compute at most this many scores at once, a chunk of query
  // rows at a time (GMA keeps its (HW/64)^2 attention: every iteration reuses it). >= 1.
  int64_t max_attention_scores = int64_t(1) << 26;
};

class FlowFormer : public FlowNet {
 public:
  explicit FlowFormer(const FlowFormerConfig& config = {});
  ~FlowFormer() override;

  // FlowFormer.forward(image1, image2, flow_init=options.flow_init). H and W must be multiples of
  // 8 (the official model does not pad: use Estimate or InputPadder) and at least 32.
  // flow_predictions: the decoder's upsampled flows (options.iters, default decoder_depth = 12;
  // other counts are not an official setting); flow = the last; flow_low = coords1 - coords0 after
  // the last update (1/8). options.corr = CorrImpl::kOnDemand never holds the all-pairs cost
  // volume: the cost maps are made, embedded and summarised chunk by chunk of source pixels, and the
  // decoder samples fmap2 at each lookup point and takes the dot product with fmap1 (bilinear
  // sampling is linear, so the same values up to float rounding).
  // ForwardTrace: fnet_fmap1 (feat_encoder(image1)), cnet_out (context_encoder(image1)),
  // corr/flow_low/delta_flow/cost_global per iteration, `named` the other official intermediates.
  FlowOutput Forward(const torch::Tensor& image1, const torch::Tensor& image2,
                     const ForwardOptions& options = {}) override;
  std::string Name() const override { return "flowformer++"; }
  int DefaultIters() const override { return config_.decoder_depth; }
  bool PadsInternally() const override { return false; }
  std::string CheckpointPrefix() const override { return "module."; }
  // 32 px: twins stage 0 samples the 1/4 map with an 8x8 stride-8 convolution.
  void ValidateInputSize(int64_t height, int64_t width) const override;
  const FlowFormerConfig& config() const { return config_; }

  struct Parts;  // memory_encoder, memory_decoder, context_encoder

 private:
  FlowFormerConfig config_;
  std::unique_ptr<Parts> parts_;
};

}  // namespace fa::nets
