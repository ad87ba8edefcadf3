#include "flowanything/nets/flow_estimator.h"

#include <cstring>
#include <stdexcept>

#include "flowanything/nets/flow_net.h"
#include "flowanything/nets/thread_share.h"
#include "flowanything/nets/tiling.h"

namespace fa::nets {

struct FlowEstimator::Impl {
  std::shared_ptr<FlowNet> net;
  EstimateOptions options;
  std::optional<TileOptions> tiles;  // tiled inference when set
  std::unique_ptr<ThreadShare> share;  // options.threads > 0: the threads the other processes leave
};

FlowEstimator::FlowEstimator(const EstimatorOptions& o) : impl_(std::make_unique<Impl>()) {
  const torch::Device device = ResolveDevice(o.device);  // before any file is read
  impl_->net = MakeFlowNet(o.model);
  if (!o.weights.empty()) LoadWeights(*impl_->net, o.weights);
  impl_->net->to(device);
  impl_->net->eval();
  impl_->options.iters = o.iters;
  impl_->options.threads = o.threads;
  if (o.threads > 0) impl_->share = std::make_unique<ThreadShare>(o.threads);
  impl_->options.scale = o.scale;
  impl_->options.corr = o.on_demand_corr ? CorrImpl::kOnDemand : CorrImpl::kAllPairs;
  impl_->options.pad_mode = o.kitti_padding ? PadMode::kKitti : PadMode::kSintel;
  impl_->options.exact = o.exact;
  if (o.tile_h > 0 || o.tile_w > 0) {
    if (o.tile_h <= 0 || o.tile_w <= 0 || o.tile_h % 8 || o.tile_w % 8)
      throw std::invalid_argument("FlowEstimator: tiles must be positive multiples of 8, got " + std::to_string(o.tile_h) +
                                  "x" + std::to_string(o.tile_w));
    TileOptions t;
    t.tile_h = o.tile_h;
    t.tile_w = o.tile_w;
    impl_->tiles = t;
  }
}

FlowEstimator::~FlowEstimator() = default;

std::string FlowEstimator::model_name() const { return impl_->net->Name(); }

namespace {

torch::Tensor ToTensor(const RgbImage& im, const char* which) {
  if (!im.data || im.width <= 0 || im.height <= 0) {
    throw std::invalid_argument(std::string("FlowEstimator: ") + which + " is empty");
  }
  const size_t row = static_cast<size_t>(im.width) * 3;
  const size_t stride = im.row_stride ? im.row_stride : row;
  if (stride < row) throw std::invalid_argument(std::string("FlowEstimator: ") + which + " row_stride too small");
  torch::Tensor t = torch::empty({im.height, im.width, 3}, torch::kUInt8);
  auto* dst = t.data_ptr<uint8_t>();
  for (int y = 0; y < im.height; ++y) std::memcpy(dst + y * row, im.data + y * stride, row);
  return t.permute({2, 0, 1}).unsqueeze(0).to(torch::kFloat32);
}

std::vector<float> Interleave(const torch::Tensor& nchw) {
  const torch::Tensor hwc = nchw[0].permute({1, 2, 0}).to(torch::kCPU, torch::kFloat32).contiguous();
  const float* p = hwc.data_ptr<float>();
  return std::vector<float>(p, p + hwc.numel());
}

}  // namespace

FlowField FlowEstimator::Estimate(const RgbImage& image1, const RgbImage& image2) const {
  if (image1.width != image2.width || image1.height != image2.height) {
    throw std::invalid_argument("FlowEstimator: the two images differ in size");
  }
  const torch::Tensor a = ToTensor(image1, "image1"), b = ToTensor(image2, "image2");
  EstimateOptions eo = impl_->options;
  if (impl_->share) eo.threads = impl_->share->Update();  // re-read before each pair (thread_share.h)
  const FlowOutput out = impl_->tiles ? EstimateTiled(*impl_->net, a, b, *impl_->tiles, eo)
                                      : fa::nets::Estimate(*impl_->net, a, b, eo);
  FlowField f;
  f.width = image1.width;
  f.height = image1.height;
  f.flow = Interleave(out.flow);
  if (out.info.defined()) f.info = Interleave(out.info);
  return f;
}

}  // namespace fa::nets
