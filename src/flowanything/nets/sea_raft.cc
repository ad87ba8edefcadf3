// SEA-RAFT. Module registration order follows the official __init__ order (state-dict order).
#include "flowanything/nets/layers.h"
#include "flowanything/nets/sea_raft.h"

#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace fa::nets {

namespace nn = torch::nn;
using torch::Tensor;

// ------------------------------------------------------------------------------------------------
// Config

std::vector<int> SeaRaftConfig::Blocks() const {
  if (pretrain == "resnet18") return {2, 2, 2};
  if (pretrain == "resnet34") return {3, 4, 6};
  throw std::invalid_argument("SEA-RAFT config '" + name + "': unknown pretrain '" + pretrain +
                              "' (expected resnet18 or resnet34)");
}

SeaRaftConfig SeaRaftConfig::Preset(const std::string& name_in) {
  std::string n = name_in;
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* prefix : {"sea-raft-", "searaft-", "sea_raft_", "spring-"}) {
    if (n.rfind(prefix, 0) == 0) n = n.substr(std::string(prefix).size());
  }
  SeaRaftConfig c;  // defaults are spring-S
  if (n == "s") return c;
  if (n == "m" || n == "l") {
    c.pretrain = "resnet34";
    c.name = n == "m" ? "spring-M" : "spring-L";
    c.iters = n == "m" ? 4 : 12;
    return c;
  }
  throw std::invalid_argument("unknown SEA-RAFT preset '" + name_in + "' (expected S, M or L)");
}

SeaRaftConfig SeaRaftConfig::FromJsonString(const std::string& text, const std::string& what) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(what + ": not valid JSON (" + e.what() + ")");
  }
  if (!j.is_object()) throw std::invalid_argument(what + ": not a JSON object");
  SeaRaftConfig c;
  try {
    if (j.contains("name")) c.name = j["name"].get<std::string>();
    if (j.contains("pretrain")) c.pretrain = j["pretrain"].get<std::string>();
    if (j.contains("dim")) c.dim = j["dim"].get<int>();
    if (j.contains("radius")) c.radius = j["radius"].get<int>();
    if (j.contains("num_blocks")) c.num_blocks = j["num_blocks"].get<int>();
    if (j.contains("initial_dim")) c.initial_dim = j["initial_dim"].get<int>();
    if (j.contains("block_dims")) c.block_dims = j["block_dims"].get<std::vector<int>>();
    if (j.contains("iters")) c.iters = j["iters"].get<int>();
    if (j.contains("use_var")) c.use_var = j["use_var"].get<bool>();
    if (j.contains("var_min")) c.var_min = j["var_min"].get<double>();
    if (j.contains("var_max")) c.var_max = j["var_max"].get<double>();
    if (j.contains("scale")) c.scale = j["scale"].get<int>();
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(what + ": a field has the wrong type (" + e.what() + ")");
  }
  if (c.block_dims.size() != 3 || c.dim <= 0 || c.radius <= 0 || c.num_blocks < 0 || c.initial_dim <= 0) {
    throw std::invalid_argument(what + ": invalid network sizes (block_dims needs 3 entries)");
  }
  try {
    c.Blocks();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(what + ": " + e.what());
  }
  return c;
}

SeaRaftConfig SeaRaftConfig::FromJsonFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(path + ": cannot open SEA-RAFT config");
  std::stringstream ss;
  ss << in.rdbuf();
  return FromJsonString(ss.str(), path);
}

// ------------------------------------------------------------------------------------------------
// Modules

namespace {

Conv2d Conv(int64_t in, int64_t out, int64_t k, int64_t stride = 1, int64_t pad = 0, int64_t groups = 1) {
  return Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).groups(groups));
}

// ReLU(x' + ReLU(bn2(conv2(ReLU(bn1(conv1 x)))))), x' = bn3(conv1x1/stride x) when shapes change.
struct BasicBlock : nn::Module {
  Conv2d conv1{nullptr}, conv2{nullptr}, down{nullptr};
  nn::BatchNorm2d bn1{nullptr}, bn2{nullptr}, bn3{nullptr};
  nn::Sequential downsample{nullptr};

  BasicBlock(int64_t in, int64_t planes, int64_t stride) {
    conv1 = register_module("conv1", Conv(in, planes, 3, stride, 1));
    conv2 = register_module("conv2", Conv(planes, planes, 3, 1, 1));
    bn1 = register_module("bn1", nn::BatchNorm2d(planes));
    bn2 = register_module("bn2", nn::BatchNorm2d(planes));
    if (!(stride == 1 && in == planes)) {
      bn3 = register_module("bn3", nn::BatchNorm2d(planes));
      down = Conv(in, planes, 1, stride, 0);  // registered as "downsample.0" only
      // The same BatchNorm under "bn3" and "downsample.1", as in the official state dict.
      downsample = register_module("downsample", nn::Sequential(down, bn3));
    }
  }
  Tensor forward(const Tensor& x) {
    // Each BatchNorm folded into its convolution under fast numerics (ConvBatchNorm, layers.h).
    auto y = fold1_(*conv1, *bn1, x).relu_();
    y = fold2_(*conv2, *bn2, y).relu_();
    const Tensor s = downsample ? fold3_(*down, *bn3, x) : x;
    return (s + y).relu_();
  }

 private:
  ConvBatchNorm fold1_, fold2_, fold3_;
};

// The ResNet trunk ("ResNetFPN"): 7x7/2 stem, three stages (strides 1, 2, 2), 1x1 output conv.
struct ResNetFPN : nn::Module {
  Conv2d conv1{nullptr}, final_conv{nullptr};
  nn::BatchNorm2d bn1{nullptr};
  std::vector<std::shared_ptr<BasicBlock>> blocks;

  ResNetFPN(const SeaRaftConfig& cfg, int64_t input_dim, int64_t output_dim) {
    conv1 = register_module("conv1", Conv(input_dim, cfg.initial_dim, 7, 2, 3));
    bn1 = register_module("bn1", nn::BatchNorm2d(cfg.initial_dim));
    const std::vector<int> counts = cfg.Blocks();
    int64_t in = cfg.initial_dim;
    for (int layer = 0; layer < 3; ++layer) {
      nn::Sequential seq;
      const int64_t dim = cfg.block_dims[layer];
      for (int b = 0; b < counts[layer]; ++b) {
        auto block = std::make_shared<BasicBlock>(b == 0 ? in : dim, dim, b == 0 && layer > 0 ? 2 : 1);
        seq->push_back(std::to_string(b), block);
        blocks.push_back(block);
      }
      register_module("layer" + std::to_string(layer + 1), seq);
      in = dim;
    }
    final_conv = register_module("final_conv", Conv(in, output_dim, 1, 1, 0));
    // Official _init_weights: kaiming_normal(fan_out, relu) conv weights, zero conv biases, BN 1/0.
    // (The official code then copies ImageNet ResNet weights, which needs a download; not done.)
    for (auto& m : modules(/*include_self=*/false)) {
      if (auto* c = m->as<Conv2d>()) {
        nn::init::kaiming_normal_(c->weight, 0.0, torch::kFanOut, torch::kReLU);
        if (c->bias.defined()) nn::init::zeros_(c->bias);
      } else if (auto* bn = m->as<nn::BatchNorm2d>()) {
        nn::init::ones_(bn->weight);
        nn::init::zeros_(bn->bias);
      }
    }
  }
  Tensor forward(const Tensor& image) {
    auto x = stem_(*conv1, *bn1, image).relu_();
    for (auto& b : blocks) x = b->forward(x);
    return final_conv->forward(x);
  }

 private:
  ConvBatchNorm stem_;
};

// proj1x1(x + gamma * MLP(LN(dwconv7x7 x))): the residual is added before the projection.
struct ConvNextBlock : nn::Module {
  Tensor gamma;
  Conv2d dwconv{nullptr}, proj{nullptr};
  nn::LayerNorm norm{nullptr};
  Linear pwconv1{nullptr}, pwconv2{nullptr};

  ConvNextBlock(int64_t dim, int64_t output_dim) {
    gamma = register_parameter("gamma", torch::full({dim}, 1e-6));
    dwconv = register_module("dwconv", Conv(dim, dim, 7, 1, 3, dim));
    norm = register_module("norm", nn::LayerNorm(nn::LayerNormOptions({dim}).eps(1e-6)));
    pwconv1 = register_module("pwconv1", Linear(dim, 4 * output_dim));
    pwconv2 = register_module("pwconv2", Linear(4 * output_dim, dim));
    proj = register_module("final", Conv(dim, output_dim, 1, 1, 0));
  }
  Tensor forward(const Tensor& input) {
    auto x = dwconv->forward(input).permute({0, 2, 3, 1});
    x = norm->forward(x);
    x = pwconv2->forward(torch::gelu(pwconv1->forward(x)));
    x = (gamma * x).permute({0, 3, 1, 2});
    return proj->forward(input + x);
  }
};

struct UpdateBlock : nn::Module {
  std::shared_ptr<nn::Module> encoder;
  Conv2d convc1{nullptr}, convc2{nullptr}, convf1{nullptr}, convf2{nullptr}, conv{nullptr};
  nn::ModuleList refine{nullptr};
  std::vector<std::shared_ptr<ConvNextBlock>> blocks;

  UpdateBlock(const SeaRaftConfig& cfg) {
    const int64_t d = cfg.dim;
    encoder = register_module("encoder", std::make_shared<nn::Module>());
    convc1 = encoder->register_module("convc1", Conv(cfg.corr_channels(), d * 2, 1, 1, 0));
    convc2 = encoder->register_module("convc2", Conv(d * 2, d + d / 2, 3, 1, 1));
    convf1 = encoder->register_module("convf1", Conv(2, d, 7, 1, 3));
    convf2 = encoder->register_module("convf2", Conv(d, d / 2, 3, 1, 1));
    conv = encoder->register_module("conv", Conv(d * 2, d - 2, 3, 1, 1));
    refine = register_module("refine", nn::ModuleList());
    for (int i = 0; i < cfg.num_blocks; ++i) {
      auto b = std::make_shared<ConvNextBlock>(2 * d + d, d);
      refine->push_back(b);
      blocks.push_back(b);
    }
  }
  Tensor forward(Tensor net, const Tensor& context, const Tensor& corr, const Tensor& flow) {
    auto cor = convc1->forward(corr).relu_();
    cor = convc2->forward(cor).relu_();
    auto flo = convf1->forward(flow).relu_();
    flo = convf2->forward(flo).relu_();
    auto out = conv->forward(torch::cat({cor, flo}, 1)).relu_();
    auto inp = torch::cat({context, torch::cat({out, flow}, 1)}, 1);
    for (auto& b : blocks) net = b->forward(torch::cat({net, inp}, 1));
    return net;
  }
};

}  // namespace

struct SeaRaft::Parts {
  std::shared_ptr<ResNetFPN> cnet, fnet;
  Conv2d init_conv{nullptr};
  nn::Sequential upsample_weight{nullptr}, flow_head{nullptr};
  std::shared_ptr<UpdateBlock> update_block;
};

SeaRaft::SeaRaft(const SeaRaftConfig& config) : config_(config), parts_(std::make_unique<Parts>()) {
  config_.Blocks();  // validates `pretrain`
  name_ = config_.name;
  const int64_t d = config_.dim;
  auto& p = *parts_;
  p.cnet = register_module("cnet", std::make_shared<ResNetFPN>(config_, 6, 2 * d));
  p.init_conv = register_module("init_conv", Conv(2 * d, 2 * d, 3, 1, 1));
  p.upsample_weight = register_module(
      "upsample_weight", nn::Sequential(Conv(d, 2 * d, 3, 1, 1), nn::ReLU(), Conv(2 * d, 64 * 9, 1, 1, 0)));
  p.flow_head = register_module("flow_head",
                                nn::Sequential(Conv(d, 2 * d, 3, 1, 1), nn::ReLU(), Conv(2 * d, 6, 3, 1, 1)));
  if (config_.iters > 0) {
    p.fnet = register_module("fnet", std::make_shared<ResNetFPN>(config_, 3, 2 * d));
    p.update_block = register_module("update_block", std::make_shared<UpdateBlock>(config_));
  }
}

SeaRaft::~SeaRaft() = default;

FlowOutput SeaRaft::Forward(const Tensor& image1_in, const Tensor& image2_in, const ForwardOptions& options) {
  if (image1_in.dim() != 4 || image1_in.size(1) != 3 || image1_in.sizes() != image2_in.sizes()) {
    throw std::invalid_argument(Name() + ": images must both be (N, 3, H, W)");
  }
  auto& p = *parts_;
  const int iters = options.iters > 0 ? options.iters : config_.iters;
  if (iters > 0 && !p.fnet) {
    throw std::invalid_argument(Name() + ": built with iters = 0 (no fnet/update_block); cannot refine");
  }
  const int64_t d = config_.dim;
  Tensor image1 = NormalizeImage(image1_in).contiguous();
  Tensor image2 = NormalizeImage(image2_in).contiguous();
  const InputPadder padder(image1.size(2), image1.size(3), PadMode::kSintel);
  image1 = padder.Pad(image1);
  image2 = padder.Pad(image2);
  const int64_t n = image1.size(0), ht = image1.size(2), wd = image1.size(3);
  CheckInputSize(ht, wd, Name().c_str());

  const Tensor cnet_raw = p.cnet->forward(torch::cat({image1, image2}, 1));
  const Tensor cnet = p.init_conv->forward(cnet_raw);
  auto split = torch::split(cnet, {d, d}, 1);
  Tensor net = split[0];
  const Tensor context = split[1];

  FlowOutput out;
  auto emit = [&](const Tensor& flow_8x, const Tensor& info_8x, const Tensor& head, const Tensor& net_now,
                  bool last) {
    if (options.trace) {
      options.trace->flow8x.push_back(flow_8x);
      options.trace->flow_head.push_back(head);
    }
    if (options.final_only && !last) return;
    const Tensor weights = ConvexWeights(.25 * p.upsample_weight->forward(net_now));
    out.flow_predictions.push_back(ConvexUpsample(8 * flow_8x, weights));
    out.info_predictions.push_back(ConvexUpsample(info_8x, weights));
  };
  // Prediction 0: direct regression from the context features.
  Tensor head = p.flow_head->forward(net);
  Tensor flow_8x = head.slice(1, 0, 2);
  Tensor info_8x = head.slice(1, 2, 6);
  emit(flow_8x, info_8x, head, net, iters <= 0);
  if (options.trace) options.trace->cnet_out = cnet_raw;

  if (iters > 0) {
    const Tensor fmap1 = p.fnet->forward(image1);
    const Tensor fmap2 = p.fnet->forward(image2);
    if (options.trace) options.trace->fnet_fmap1 = fmap1;
    const CorrBlock corr_fn(fmap1, fmap2, config_.corr_levels(), config_.radius, CorrPyramid::kDownsampleFmap2,
                            options.corr);
    const Tensor grid = CoordsGrid(n, ht / 8, wd / 8, image1.options());
    for (int itr = 0; itr < iters; ++itr) {
      flow_8x = flow_8x.detach();
      const Tensor coords2 = (grid + flow_8x).detach();
      const Tensor corr = corr_fn(coords2);
      if (options.trace) options.trace->corr.push_back(corr);
      net = p.update_block->forward(net, context, corr, flow_8x);
      head = p.flow_head->forward(net);
      flow_8x = flow_8x + head.slice(1, 0, 2);
      info_8x = head.slice(1, 2, 6);  // replaced, not accumulated
      emit(flow_8x, info_8x, head, net, itr + 1 == iters);
    }
  }
  for (auto& f : out.flow_predictions) f = padder.Unpad(f);
  for (auto& i : out.info_predictions) i = padder.Unpad(i);
  out.flow = out.flow_predictions.back();
  out.info = out.info_predictions.back();
  out.flow_low = flow_8x;
  return out;
}

torch::Tensor SeaRaftMixtureNll(const torch::Tensor& flow, const torch::Tensor& info, const torch::Tensor& flow_gt,
                                const SeaRaftConfig& config) {
  const double var_max = config.use_var ? config.var_max : 0.0;
  const double var_min = config.use_var ? config.var_min : 0.0;
  const Tensor raw_b = info.slice(1, 2, 4);
  const Tensor weight = info.slice(1, 0, 2);
  const Tensor log_b = torch::stack({torch::clamp(raw_b.select(1, 0), 0.0, var_max),
                                     torch::clamp(raw_b.select(1, 1), var_min, 0.0)},
                                    1);
  // term2: (N, 2 components, 2 mixtures, H, W); term1: (N, 2 mixtures, H, W)
  const Tensor term2 = (flow_gt - flow).abs().unsqueeze(2) * torch::exp(-log_b).unsqueeze(1);
  const Tensor term1 = weight - std::log(2.0) - log_b;
  return torch::logsumexp(weight, 1, /*keepdim=*/true) - torch::logsumexp(term1.unsqueeze(1) - term2, 2);
}

}  // namespace fa::nets
