// RAFT full and small. Module registration order follows the official __init__ order so that
// ModuleStateDict() lists the keys in the official state-dict order.
#include "flowanything/nets/layers.h"
#include "flowanything/nets/raft.h"
#include "flowanything/nets/sep_conv_gru.h"

#include <torch/nn/functional/batchnorm.h>
#include <torch/nn/functional/instancenorm.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/any.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/instancenorm.h>
#include <torch/nn/modules/linear.h>

#include <stdexcept>

namespace fa::nets {

namespace nn = torch::nn;
using torch::Tensor;

namespace {

enum class NormKind { kBatch, kInstance, kNone };

nn::AnyModule MakeNorm(NormKind kind, int64_t channels) {
  switch (kind) {
    case NormKind::kBatch: return nn::AnyModule(nn::BatchNorm2d(channels));
    case NormKind::kInstance: return nn::AnyModule(nn::InstanceNorm2d(channels));
    case NormKind::kNone: break;
  }
  return nn::AnyModule(nn::Identity());  // 'none': an empty nn.Sequential, no state
}

// norm(x); an instance norm through InstanceNorm (layers.h: our own pass under fast numerics).
Tensor Norm(nn::AnyModule& norm, const Tensor& x) {
  if (auto* in = norm.ptr()->as<nn::InstanceNorm2dImpl>()) return InstanceNorm(*in, x);
  return norm.forward(x);
}

Conv2d Conv(int64_t in, int64_t out, int64_t k, int64_t stride = 1, int64_t pad = 0) {
  return Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(pad));
}

struct Block : nn::Module {
  virtual Tensor forward(const Tensor& x) = 0;
};

// ReLU(x' + ReLU(norm2(conv2(ReLU(norm1(conv1 x)))))), x' = norm3(conv1x1/stride x) if stride != 1.
struct ResidualBlock : Block {
  Conv2d conv1{nullptr}, conv2{nullptr};
  nn::AnyModule norm1, norm2, norm3;
  nn::Sequential downsample{nullptr};

  ResidualBlock(int64_t in, int64_t planes, NormKind norm, int64_t stride) {
    conv1 = register_module("conv1", Conv(in, planes, 3, stride, 1));
    conv2 = register_module("conv2", Conv(planes, planes, 3, 1, 1));
    norm1 = MakeNorm(norm, planes);
    register_module("norm1", norm1.ptr());
    norm2 = MakeNorm(norm, planes);
    register_module("norm2", norm2.ptr());
    if (stride != 1) {
      norm3 = MakeNorm(norm, planes);
      register_module("norm3", norm3.ptr());
      nn::Sequential ds;
      ds->push_back(Conv(in, planes, 1, stride, 0));
      ds->push_back(norm3);  // the same module: "norm3" and "downsample.1" alias
      downsample = register_module("downsample", ds);
    }
  }
  Tensor forward(const Tensor& x) override {
    auto y = Norm(norm1, conv1->forward(x)).relu_();
    y = Norm(norm2, conv2->forward(y)).relu_();
    const Tensor s = downsample ? downsample->forward(x) : x;
    return (s + y).relu_();
  }
};

// 1x1 (planes/4) -> 3x3/stride (planes/4) -> 1x1 (planes), each norm + ReLU; downsample 1x1 + norm4.
struct BottleneckBlock : Block {
  Conv2d conv1{nullptr}, conv2{nullptr}, conv3{nullptr};
  nn::AnyModule norm1, norm2, norm3, norm4;
  nn::Sequential downsample{nullptr};

  BottleneckBlock(int64_t in, int64_t planes, NormKind norm, int64_t stride) {
    conv1 = register_module("conv1", Conv(in, planes / 4, 1, 1, 0));
    conv2 = register_module("conv2", Conv(planes / 4, planes / 4, 3, stride, 1));
    conv3 = register_module("conv3", Conv(planes / 4, planes, 1, 1, 0));
    norm1 = MakeNorm(norm, planes / 4);
    register_module("norm1", norm1.ptr());
    norm2 = MakeNorm(norm, planes / 4);
    register_module("norm2", norm2.ptr());
    norm3 = MakeNorm(norm, planes);
    register_module("norm3", norm3.ptr());
    if (stride != 1) {
      norm4 = MakeNorm(norm, planes);
      register_module("norm4", norm4.ptr());
      nn::Sequential ds;
      ds->push_back(Conv(in, planes, 1, stride, 0));
      ds->push_back(norm4);
      downsample = register_module("downsample", ds);
    }
  }
  Tensor forward(const Tensor& x) override {
    auto y = Norm(norm1, conv1->forward(x)).relu_();
    y = Norm(norm2, conv2->forward(y)).relu_();
    y = Norm(norm3, conv3->forward(y)).relu_();
    const Tensor s = downsample ? downsample->forward(x) : x;
    return (s + y).relu_();
  }
};

// BasicEncoder (widths 64/96/128, ResidualBlocks) or SmallEncoder (32/64/96, BottleneckBlocks).
struct Encoder : nn::Module {
  nn::AnyModule norm1;
  Conv2d conv1{nullptr}, conv2{nullptr};
  std::vector<std::shared_ptr<Block>> blocks;

  Encoder(bool small, int64_t output_dim, NormKind norm) {
    const int64_t stem = small ? 32 : 64;
    const int64_t widths[3] = {small ? 32 : 64, small ? 64 : 96, small ? 96 : 128};
    norm1 = MakeNorm(norm, stem);
    register_module("norm1", norm1.ptr());
    conv1 = register_module("conv1", Conv(3, stem, 7, 2, 3));
    int64_t in = stem;
    for (int layer = 0; layer < 3; ++layer) {
      nn::Sequential seq;
      const int64_t stride = layer == 0 ? 1 : 2;
      for (int b = 0; b < 2; ++b) {
        std::shared_ptr<Block> block;
        if (small) {
          block = std::make_shared<BottleneckBlock>(b == 0 ? in : widths[layer], widths[layer], norm,
                                                    b == 0 ? stride : 1);
        } else {
          block = std::make_shared<ResidualBlock>(b == 0 ? in : widths[layer], widths[layer], norm,
                                                  b == 0 ? stride : 1);
        }
        seq->push_back(std::to_string(b), block);
        blocks.push_back(block);
      }
      register_module("layer" + std::to_string(layer + 1), seq);
      in = widths[layer];
    }
    conv2 = register_module("conv2", Conv(in, output_dim, 1, 1, 0));
    // Official init: kaiming_normal(fan_out, relu) conv weights (biases keep the default init),
    // norm weights 1 and biases 0.
    for (auto& m : modules(/*include_self=*/false)) {
      if (auto* c = m->as<Conv2d>()) {
        nn::init::kaiming_normal_(c->weight, 0.0, torch::kFanOut, torch::kReLU);
      } else if (auto* bn = m->as<nn::BatchNorm2d>()) {
        nn::init::ones_(bn->weight);
        nn::init::zeros_(bn->bias);
      }
    }
  }
  Tensor forward(const Tensor& image) {
    auto x = Norm(norm1, conv1->forward(image)).relu_();
    for (auto& b : blocks) x = b->forward(x);
    return conv2->forward(x);
  }
};

struct FlowHead : nn::Module {
  Conv2d conv1{nullptr}, conv2{nullptr};
  FlowHead(int64_t in, int64_t hidden) {
    conv1 = register_module("conv1", Conv(in, hidden, 3, 1, 1));
    conv2 = register_module("conv2", Conv(hidden, 2, 3, 1, 1));
  }
  Tensor forward(const Tensor& x) { return conv2->forward(conv1->forward(x).relu_()); }
};

// GRU with 3x3 convolutions (RAFT-small).
struct ConvGRU : nn::Module {
  Conv2d convz{nullptr}, convr{nullptr}, convq{nullptr};
  ConvGRU(int64_t hidden, int64_t input) {
    convz = register_module("convz", Conv(hidden + input, hidden, 3, 1, 1));
    convr = register_module("convr", Conv(hidden + input, hidden, 3, 1, 1));
    convq = register_module("convq", Conv(hidden + input, hidden, 3, 1, 1));
  }
  Tensor forward(const Tensor& h, const Tensor& x) {
    auto hx = torch::cat({h, x}, 1);
    const auto [z_in, r_in] = zr_(*convz, *convr, hx);  // the gates' convolutions share their input
    auto z = torch::sigmoid(z_in);
    auto r = torch::sigmoid(r_in);
    auto q = torch::tanh(convq->forward(torch::cat({r * h, x}, 1)));
    return (1 - z) * h + z * q;
  }

 private:
  ConvPair zr_;
};

struct UpdateOut {
  Tensor net, mask, delta_flow;
};

// Motion encoder + GRU + flow head (+ mask head for the full model).
struct UpdateBlock : nn::Module {
  bool small;
  // encoder
  std::shared_ptr<nn::Module> encoder;
  Conv2d convc1{nullptr}, convc2{nullptr}, convf1{nullptr}, convf2{nullptr}, conv{nullptr};
  std::shared_ptr<ConvGRU> gru_small;
  std::shared_ptr<SepConvGRU> gru_sep;
  std::shared_ptr<FlowHead> flow_head;
  nn::Sequential mask{nullptr};

  UpdateBlock(bool is_small, int64_t corr_planes, int64_t hidden) : small(is_small) {
    encoder = register_module("encoder", std::make_shared<nn::Module>());
    if (small) {
      convc1 = encoder->register_module("convc1", Conv(corr_planes, 96, 1, 1, 0));
      convf1 = encoder->register_module("convf1", Conv(2, 64, 7, 1, 3));
      convf2 = encoder->register_module("convf2", Conv(64, 32, 3, 1, 1));
      conv = encoder->register_module("conv", Conv(128, 80, 3, 1, 1));
      gru_small = register_module("gru", std::make_shared<ConvGRU>(hidden, 82 + 64));
      flow_head = register_module("flow_head", std::make_shared<FlowHead>(hidden, 128));
    } else {
      convc1 = encoder->register_module("convc1", Conv(corr_planes, 256, 1, 1, 0));
      convc2 = encoder->register_module("convc2", Conv(256, 192, 3, 1, 1));
      convf1 = encoder->register_module("convf1", Conv(2, 128, 7, 1, 3));
      convf2 = encoder->register_module("convf2", Conv(128, 64, 3, 1, 1));
      conv = encoder->register_module("conv", Conv(64 + 192, 128 - 2, 3, 1, 1));
      gru_sep = register_module("gru", std::make_shared<SepConvGRU>(hidden, 128 + hidden));
      flow_head = register_module("flow_head", std::make_shared<FlowHead>(hidden, 256));
      mask = register_module("mask", nn::Sequential(Conv(128, 256, 3, 1, 1), nn::ReLU(),
                                                    Conv(256, 64 * 9, 1, 1, 0)));
    }
  }

  // with_mask: compute the upsampling mask (the full model; skipped where no prediction is kept).
  UpdateOut forward(const Tensor& net, const Tensor& inp, const Tensor& corr, const Tensor& flow, bool with_mask) {
    auto cor = convc1->forward(corr).relu_();
    if (!small) cor = convc2->forward(cor).relu_();
    auto flo = convf1->forward(flow).relu_();
    flo = convf2->forward(flo).relu_();
    auto out = conv->forward(torch::cat({cor, flo}, 1)).relu_();
    auto motion = torch::cat({out, flow}, 1);
    auto x = torch::cat({inp, motion}, 1);
    UpdateOut r;
    r.net = small ? gru_small->forward(net, x) : gru_sep->forward(net, x);
    r.delta_flow = flow_head->forward(r.net);
    if (!small && with_mask) r.mask = .25 * mask->forward(r.net);  // scaled to balance gradients
    return r;
  }
};

}  // namespace

struct Raft::Parts {
  std::shared_ptr<Encoder> fnet, cnet;
  std::shared_ptr<UpdateBlock> update_block;
};

Raft::Raft(const RaftConfig& config) : config_(config), parts_(std::make_unique<Parts>()) {
  const bool small = config_.small;
  const int64_t hdim = config_.hidden_dim(), cdim = config_.context_dim();
  parts_->fnet = register_module("fnet", std::make_shared<Encoder>(small, small ? 128 : 256, NormKind::kInstance));
  parts_->cnet = register_module("cnet", std::make_shared<Encoder>(small, hdim + cdim,
                                                                   small ? NormKind::kNone : NormKind::kBatch));
  const int64_t r = config_.corr_radius();
  parts_->update_block = register_module(
      "update_block", std::make_shared<UpdateBlock>(small, config_.corr_levels * (2 * r + 1) * (2 * r + 1), hdim));
}

Raft::~Raft() = default;

FlowOutput Raft::Forward(const Tensor& image1_in, const Tensor& image2_in, const ForwardOptions& options) {
  if (image1_in.dim() != 4 || image1_in.size(1) != 3 || image1_in.sizes() != image2_in.sizes()) {
    throw std::invalid_argument(Name() + ": images must both be (N, 3, H, W)");
  }
  const int64_t n = image1_in.size(0), ht = image1_in.size(2), wd = image1_in.size(3);
  if (ht % 8 != 0 || wd % 8 != 0) {
    throw std::invalid_argument(Name() + ": H and W must be multiples of 8 (got " + std::to_string(ht) + "x" +
                                std::to_string(wd) + "); pad with InputPadder or use Estimate()");
  }
  CheckInputSize(ht, wd, Name().c_str());
  const int iters = options.iters > 0 ? options.iters : config_.iters;
  const int64_t hdim = config_.hidden_dim(), cdim = config_.context_dim();

  const Tensor image1 = NormalizeImage(image1_in).contiguous();
  const Tensor image2 = NormalizeImage(image2_in).contiguous();

  // fnet runs on both images as one batch, like BasicEncoder.forward on a list.
  auto fmaps = parts_->fnet->forward(torch::cat({image1, image2}, 0)).split({n, n}, 0);
  const Tensor fmap1 = fmaps[0].to(torch::kFloat32), fmap2 = fmaps[1].to(torch::kFloat32);
  const CorrBlock corr_fn(fmap1, fmap2, config_.corr_levels, config_.corr_radius(), CorrPyramid::kPoolVolume,
                          options.corr);

  const Tensor cnet = parts_->cnet->forward(image1);
  auto parts = torch::split(cnet, {hdim, cdim}, 1);
  Tensor net = torch::tanh(parts[0]);
  const Tensor inp = torch::relu(parts[1]);
  if (options.trace) {
    options.trace->fnet_fmap1 = fmap1;
    options.trace->cnet_out = cnet;
  }

  const Tensor coords0 = CoordsGrid(n, ht / 8, wd / 8, image1.options());
  Tensor coords1 = CoordsGrid(n, ht / 8, wd / 8, image1.options());
  if (options.flow_init.defined()) coords1 = coords1 + options.flow_init;

  FlowOutput out;
  for (int itr = 0; itr < iters; ++itr) {
    coords1 = coords1.detach();
    const Tensor corr = corr_fn(coords1);
    const Tensor flow = coords1 - coords0;
    const bool keep = !options.final_only || itr + 1 == iters;
    UpdateOut u = parts_->update_block->forward(net, inp, corr, flow, keep);
    net = u.net;
    coords1 = coords1 + u.delta_flow;
    const Tensor flow_low = coords1 - coords0;
    if (keep) {
      out.flow_predictions.push_back(config_.small ? UpFlow8(flow_low)
                                                   : ConvexUpsample(8 * flow_low, ConvexWeights(u.mask)));
    }
    if (options.trace) {
      options.trace->corr.push_back(corr);
      options.trace->flow_low.push_back(flow_low);
      options.trace->delta_flow.push_back(u.delta_flow);
    }
  }
  out.flow_low = coords1 - coords0;
  if (!out.flow_predictions.empty()) out.flow = out.flow_predictions.back();
  return out;
}

}  // namespace fa::nets
