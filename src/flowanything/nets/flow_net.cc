#include "flowanything/nets/flow_net.h"

#include "flowanything/nets/numerics.h"
#include "flowanything/nets/memory_policy.h"

#include <torch/nn/functional/batchnorm.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/cuda.h>
#include <torch/utils.h>
#include <ATen/Context.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <set>
#include <stdexcept>

#include "flowanything/nets/checkpoint.h"
#include "flowanything/nets/flowformer.h"
#include "flowanything/nets/raft.h"
#include "flowanything/nets/sea_raft.h"

namespace fa::nets {

void FlowNet::FreezeBn() {
  for (auto& m : modules(/*include_self=*/false)) {
    if (auto* bn = m->as<torch::nn::BatchNorm2d>()) bn->eval();
  }
}

std::vector<torch::Tensor> FlowNet::UniqueParameters() const {
  std::vector<torch::Tensor> out;
  std::set<const void*> seen;
  for (const auto& p : named_parameters(/*recurse=*/true)) {
    if (seen.insert(p.value().unsafeGetTensorImpl()).second) out.push_back(p.value());
  }
  return out;
}

void FlowNet::ValidateInputSize(int64_t height, int64_t width) const {
  CheckInputSize(height, width, Name().c_str());
}

int64_t FlowNet::ParameterCount() const {
  int64_t n = 0;
  for (const auto& p : UniqueParameters()) n += p.numel();
  return n;
}

torch::Device ResolveDevice(const std::string& name) {
  if (name == "cpu") return torch::Device(torch::kCPU);
  const bool built = at::hasCUDA();
  const int64_t count = built ? static_cast<int64_t>(torch::cuda::device_count()) : 0;
  if (name == "auto") return count > 0 ? torch::Device(torch::kCUDA, 0) : torch::Device(torch::kCPU);
  int64_t index = -1;
  if (name == "cuda") index = 0;
  if (name.size() > 5 && name.compare(0, 5, "cuda:") == 0 && name.size() < 9 &&
      std::all_of(name.begin() + 5, name.end(), [](unsigned char c) { return std::isdigit(c); }))
    index = std::stoll(name.substr(5));
  if (index < 0) throw std::invalid_argument("device '" + name + "' is not cpu, cuda, cuda:N or auto");
  if (!built)
    throw std::invalid_argument("device '" + name + "': no CUDA: this LibTorch build has none, or the machine no CUDA "
                                "device or driver (Debian's libtorch-dev is CPU only; build against a CUDA LibTorch, "
                                "docs/networks.md), use cpu");
  if (index >= count)
    throw std::invalid_argument("device '" + name + "': this machine has " + std::to_string(count) + " CUDA device(s)");
  return torch::Device(torch::kCUDA, static_cast<c10::DeviceIndex>(index));
}

std::shared_ptr<FlowNet> MakeFlowNet(const std::string& name_or_config) {
  std::string n = name_or_config;
  const bool is_json = n.size() > 5 && n.compare(n.size() - 5, 5, ".json") == 0;
  if (is_json) return std::make_shared<SeaRaft>(SeaRaftConfig::FromJsonFile(name_or_config));
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  std::replace(n.begin(), n.end(), '_', '-');
  if (n == "raft") return std::make_shared<Raft>(RaftConfig{});
  if (n == "raft-small") {
    RaftConfig c;
    c.small = true;
    return std::make_shared<Raft>(c);
  }
  if (n == "sea-raft-s" || n == "sea-raft-m" || n == "sea-raft-l" || n == "searaft-s" || n == "searaft-m" ||
      n == "searaft-l") {
    auto net = std::make_shared<SeaRaft>(SeaRaftConfig::Preset(n));
    return net;
  }
  if (n == "flowformer++" || n == "flowformerpp" || n == "flowformer-pp") {
    return std::make_shared<FlowFormer>(FlowFormerConfig{});
  }
  throw std::invalid_argument("unknown flow network '" + name_or_config +
                              "' (expected raft, raft-small, sea-raft-s, sea-raft-m, sea-raft-l, flowformer++ "
                              "or a SEA-RAFT config .json)");
}

void LoadWeights(FlowNet& net, const std::string& path) {
  LoadStateDict(net, ReadCheckpoint(path), path);
}

void SaveWeights(FlowNet& net, const std::string& path) {
  StateDict sd = ModuleStateDict(net);
  const std::string prefix = net.CheckpointPrefix();
  if (!prefix.empty()) {
    for (auto& e : sd.entries) e.first = prefix + e.first;
    // Metadata as PyTorch writes it for a wrapper: "" for the wrapper, then "module", "module.x".
    const std::string base = prefix.substr(0, prefix.size() - 1);
    std::vector<std::pair<std::string, int64_t>> meta = {{"", 1}};
    for (const auto& [k, v] : sd.metadata) meta.emplace_back(k.empty() ? base : prefix + k, v);
    sd.metadata = std::move(meta);
  }
  const bool st = path.size() >= 12 && path.compare(path.size() - 12, 12, ".safetensors") == 0;
  if (st) {
    WriteSafetensors(sd, path);
  } else {
    WritePth(sd, path);
  }
}

namespace {

torch::Tensor AsBatch(const torch::Tensor& img, const char* which) {
  torch::Tensor t = img;
  if (t.dim() == 3) t = t.unsqueeze(0);
  if (t.dim() != 4 || t.size(1) != 3) {
    throw std::invalid_argument(std::string("Estimate: ") + which + " must be (N, 3, H, W) or (3, H, W) RGB");
  }
  return t.to(torch::kFloat32);
}

}  // namespace

FlowOutput Estimate(FlowNet& net, const torch::Tensor& image1, const torch::Tensor& image2,
                    const EstimateOptions& options) {
  if (options.threads > 0) torch::set_num_threads(options.threads);
  KeepFreedMemoryForReuse();
  torch::NoGradGuard no_grad;
  const FastNumericsScope numerics(!options.exact);
  net.eval();
  const auto params = net.parameters();
  const torch::Device device = params.empty() ? torch::Device(torch::kCPU) : params.front().device();
  const torch::Tensor im1 = AsBatch(image1, "image1").to(device);
  const torch::Tensor im2 = AsBatch(image2, "image2").to(device);
  if (im1.sizes() != im2.sizes()) throw std::invalid_argument("Estimate: the two images differ in size");
  ForwardOptions fo;
  fo.iters = options.iters;
  fo.corr = options.corr;
  fo.final_only = !options.all_predictions;

  if (!net.PadsInternally()) {  // RAFT (evaluate.py), FlowFormer++ (visualize_flow.compute_flow):
                                // replicate-pad to multiples of 8, unpad the outputs
    const InputPadder padder(im1.size(2), im1.size(3), options.pad_mode);
    net.ValidateInputSize(padder.padded_height(), padder.padded_width());
    FlowOutput out = net.Forward(padder.Pad(im1), padder.Pad(im2), fo);
    for (auto& f : out.flow_predictions) f = padder.Unpad(f);
    out.flow = out.flow_predictions.empty() ? torch::Tensor() : out.flow_predictions.back();
    return out;
  }
  // SEA-RAFT: evaluate.calc_flow, run at 2^scale.
  const int scale = options.scale.value_or(net.EvalScale());
  if (scale == 0) return net.Forward(im1, im2, fo);
  const double down = std::pow(2.0, scale), up = std::pow(0.5, scale);
  const torch::Tensor s1 = ResizeBilinear(im1, down), s2 = ResizeBilinear(im2, down);
  {
    const InputPadder padder(s1.size(2), s1.size(3));
    if (padder.padded_height() < 128 || padder.padded_width() < 128) {
      throw std::invalid_argument(
          net.Name() + ": at scale " + std::to_string(scale) + " the " + std::to_string(im1.size(2)) + "x" +
          std::to_string(im1.size(3)) + " input runs at " + std::to_string(s1.size(2)) + "x" +
          std::to_string(s1.size(3)) + ", under the 128 px minimum; use a larger input or scale 0");
    }
  }
  FlowOutput out = net.Forward(s1, s2, fo);
  for (auto& f : out.flow_predictions) f = ResizeBilinear(f, up) * up;
  for (auto& i : out.info_predictions) i = ResizeArea(i, up);
  out.flow = out.flow_predictions.back();
  out.info = out.info_predictions.back();
  return out;
}

}  // namespace fa::nets
