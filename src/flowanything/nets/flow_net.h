// Native LibTorch optical-flow networks: RAFT, RAFT-small (princeton-vl/RAFT), SEA-RAFT S/M/L
// (princeton-vl/SEA-RAFT) and FlowFormer++ (XiaoyuShi97/FlowFormerPlusPlus), reproducing the
// official PyTorch models numerically and loading their checkpoint files (.pth with or without
// `module.`, .safetensors).
//
// Quick use (inference):
//   auto net = fa::nets::MakeFlowNet("sea-raft-s");  // or "raft", "raft-small", "flowformer++", a config .json
//   fa::nets::LoadWeights(*net, "Tartan-C-T-TSKH-spring540x960-S.pth");
//   fa::nets::FlowOutput out = fa::nets::Estimate(*net, img1, img2);  // (N,3,H,W) RGB 0..255
//   out.flow;  // (N, 2, H, W) float32, channel 0 = x (u), pixels
// A torch-free wrapper for callers that do not want LibTorch headers is in flow_estimator.h.
//
// Training: FlowNet is a torch::nn::Module. Forward() is autograd-compatible and returns every
// prediction; train()/eval() and FreezeBn() behave as in PyTorch. IMPORTANT: modules registered
// under two names (the aliased BatchNorm `norm3`/`bn3` == `downsample.1`, as in the official state
// dicts) make LibTorch's parameters()/named_parameters() list those tensors twice. Give optimizers
// and gradient clipping UniqueParameters() (PyTorch's model.parameters() equivalent).
#pragma once

#include <torch/nn/module.h>
#include <torch/types.h>

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "flowanything/nets/corr.h"
#include "flowanything/nets/flow_ops.h"

namespace fa::nets {

// Intermediate tensors of one forward pass (for debugging and tests). Filled when
// ForwardOptions::trace is set; all at 1/8 resolution of the (padded) input.
struct ForwardTrace {
  torch::Tensor fnet_fmap1;             // fnet(image1)
  torch::Tensor cnet_out;               // raw context-encoder output (SEA-RAFT: before init_conv)
  std::vector<torch::Tensor> corr;      // correlation features fed to each update
  std::vector<torch::Tensor> flow_low;  // RAFT: coords1 - coords0 after each update
  std::vector<torch::Tensor> delta_flow;  // RAFT: each update's delta
  std::vector<torch::Tensor> flow8x;      // SEA-RAFT: 1/8 flow entering the upsampler (iters+1)
  std::vector<torch::Tensor> flow_head;   // SEA-RAFT: raw 6-channel flow_head output (iters+1)
  std::vector<torch::Tensor> cost_global;  // FlowFormer++: decoder cross-attention output per iteration
  // FlowFormer++: the other official intermediates by their reference names (context_encoder_out,
  // feat_encoder_img1/2, cost_maps, patch_embed_tokens, cost_memory, decoder_context_proj,
  // gma_attention). FlowFormer++ also fills fnet_fmap1, cnet_out, corr, flow_low, delta_flow.
  std::map<std::string, torch::Tensor> named;
};

struct ForwardOptions {
  int iters = 0;               // refinement iterations; <= 0: the model's default
  torch::Tensor flow_init;     // RAFT, FlowFormer++: optional (N, 2, H/8, W/8) warm start
  CorrImpl corr = CorrImpl::kAllPairs;
  ForwardTrace* trace = nullptr;
  // Only the last prediction is upsampled and returned (flow_predictions and info_predictions then
  // hold it alone): the mask heads and convex upsampling of the other iterations are skipped. The
  // refinement itself, and so the final flow, is unchanged. Estimate() sets it (inference).
  bool final_only = false;
};

struct FlowOutput {
  torch::Tensor flow;  // (N, 2, H, W) final flow (last prediction), channel 0 = x, pixels
  torch::Tensor info;  // SEA-RAFT only: (N, 4, H, W) raw (w0, w1, beta0, beta1) of the final
                       // prediction (mixture of Laplace: weights logits and log-scales, unclamped)
  torch::Tensor flow_low;                      // final flow at 1/8 of the (padded) input
  std::vector<torch::Tensor> flow_predictions;  // every full-resolution prediction, in order
                                                // (RAFT: iters; SEA-RAFT: iters + 1, the first
                                                // being the direct regression)
  std::vector<torch::Tensor> info_predictions;  // SEA-RAFT: info of each prediction
};

class FlowNet : public torch::nn::Module {
 public:
  // image1, image2: (N, 3, H, W) float32 RGB in 0..255 (not normalised; the model does it).
  // RAFT, FlowFormer++: H and W must be multiples of 8 (pad with InputPadder, or use Estimate);
  // SEA-RAFT pads and unpads internally like the official model. The padded size must be >= 128 px
  // per side for RAFT/SEA-RAFT, >= 32 px for FlowFormer++ (std::invalid_argument otherwise; see
  // ValidateInputSize). Uses the current grad mode and train/eval mode.
  virtual FlowOutput Forward(const torch::Tensor& image1, const torch::Tensor& image2,
                             const ForwardOptions& options = {}) = 0;
  // "raft", "raft-small", "sea-raft-s", ... (the preset or config name)
  virtual std::string Name() const = 0;
  virtual int DefaultIters() const = 0;
  // True for SEA-RAFT (pads inside Forward), false for RAFT and FlowFormer++.
  virtual bool PadsInternally() const = 0;
  // Throws std::invalid_argument when a (padded) input of height x width is below the model's
  // minimum: 128 px per side for RAFT/SEA-RAFT (CheckInputSize), 32 px for FlowFormer++.
  virtual void ValidateInputSize(int64_t height, int64_t width) const;
  // SEA-RAFT evaluation scale from its config (calc_flow: run at 2^scale); 0 for RAFT.
  virtual int EvalScale() const { return 0; }
  // Prefix of the official state-dict keys: "module." for RAFT and FlowFormer++ (DataParallel), ""
  // for SEA-RAFT.
  virtual std::string CheckpointPrefix() const = 0;

  // Puts every BatchNorm module in eval mode (running statistics used and frozen; affine
  // parameters still trainable), like RAFT.freeze_bn(). Call it after train().
  void FreezeBn();
  // Parameters without the duplicates that aliased modules cause, in named_parameters() order.
  std::vector<torch::Tensor> UniqueParameters() const;
  // Number of distinct parameter elements (the official parameter count).
  int64_t ParameterCount() const;
};

// "cpu", "cuda" (= cuda:0), "cuda:N" or "auto" (the first CUDA device when this LibTorch has CUDA
// and one is present, else the CPU). Throws std::invalid_argument naming the request for another
// name, or when CUDA is asked for and this LibTorch build has none (Debian's libtorch-dev is CPU
// only) or the machine has no such device.
torch::Device ResolveDevice(const std::string& name);

// Builds a network with random weights (initialised like the official constructors, except that
// SEA-RAFT's ImageNet-pretrained ResNet weights are not downloaded).
//   "raft", "raft-small"                   RAFT full / small
//   "sea-raft-s", "sea-raft-m", "sea-raft-l" SEA-RAFT as the released config/eval/spring-{S,M,L}.json
//                                          (S: resnet18, M/L: resnet34; iters 4/4/12; scale -1)
//   "flowformer++" (also "flowformerpp", "flowformer-pp")
//                                          FlowFormer++ (configs/submissions.py, percostformer3 + GMA)
//   a path ending in ".json"               a SEA-RAFT config file (config/eval/*.json, train/*.json)
// Throws std::invalid_argument for an unknown name.
std::shared_ptr<FlowNet> MakeFlowNet(const std::string& name_or_config);

// Loads a .pth (torch.save of a state dict, with or without "module.") or .safetensors file
// strictly (see LoadStateDict in checkpoint.h): one CheckpointError naming the file lists every
// missing/unexpected/mis-shaped key.
void LoadWeights(FlowNet& net, const std::string& path);
// Saves in the official layout: ".safetensors" -> safetensors (save_model layout); anything else
// -> torch 1.13 .pth zip; RAFT and FlowFormer++ keys get "module." like their official checkpoints.
void SaveWeights(FlowNet& net, const std::string& path);

struct EstimateOptions {
  int iters = 0;     // <= 0: the model's default (RAFT 12, SEA-RAFT from its config, FlowFormer++ 12)
  int threads = 0;   // > 0: torch::set_num_threads(threads) first (process-wide setting)
  // SEA-RAFT only: run at 2^scale of the input size and resize the flow back (evaluate.calc_flow;
  // the spring-* presets use -1). Unset: the config's value.
  std::optional<int> scale;
  // RAFT / FlowFormer++ padding (replicate; FlowFormer++'s visualize_flow uses sintel mode).
  // SEA-RAFT always pads in sintel mode.
  PadMode pad_mode = PadMode::kSintel;
  CorrImpl corr = CorrImpl::kAllPairs;
  // Return every iteration's full-resolution prediction in flow_predictions (and SEA-RAFT's
  // info_predictions); by default only the final one is computed (ForwardOptions::final_only).
  bool all_predictions = false;
  // true: bit for bit the official outputs. false: fast numerics (numerics.h: Winograd 3x3
  // convolutions where the CPU has them, ...), within the reference tolerances of the official outputs.
  bool exact = false;
};

// Inference without autograd (NoGradGuard), in eval mode (switches the net to eval()), on the
// device of the net's parameters (the inputs are moved there; the outputs stay there). Accepts
// (N, 3, H, W) or (3, H, W) RGB tensors, float 0..255 or uint8, any size whose padded (and, for
// SEA-RAFT, scaled) sides are >= 128 px (FlowFormer++: >= 32 px). RAFT and FlowFormer++ inputs are
// padded (replicate, sintel mode by default; for FlowFormer++ this is visualize_flow.compute_flow
// without tiles) and the outputs unpadded. All returned full-resolution tensors have the input
// size (flow_low excepted: 1/8 of the padded size). For the official tiled FlowFormer++
// evaluation (evaluate_FlowFormer_tile.py) see EstimateTiled in tiling.h.
FlowOutput Estimate(FlowNet& net, const torch::Tensor& image1, const torch::Tensor& image2,
                    const EstimateOptions& options = {});

}  // namespace fa::nets
