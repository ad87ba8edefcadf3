#include "flowanything/nets/layers.h"

#include "flowanything/nets/numerics.h"
#include "flowanything/nets/winograd_1d.h"

#include <ATen/Parallel.h>
#include <ATen/autocast_mode.h>
#include <ATen/record_function.h>
#include <torch/torch.h>

#include <array>
#include <atomic>
#include <cmath>
#include <initializer_list>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#if FA_NETS_HAVE_DNNL
#include <oneapi/dnnl/dnnl.hpp>
#endif

namespace fa::nets {
namespace {

std::atomic<int64_t> g_winograd_forwards{0};
std::atomic<int64_t> g_onednn_products{0};

// A kh x kw, stride-1, undilated, single-group, untransposed convolution with its padding given as
// numbers: the padding, else nullptr.
const torch::ExpandingArray<2>* PlainConvPadding(const torch::nn::detail::ConvNdOptions<2>& o, int64_t kh, int64_t kw) {
  const bool plain = (*o.kernel_size())[0] == kh && (*o.kernel_size())[1] == kw && (*o.stride())[0] == 1 &&
                     (*o.stride())[1] == 1 && (*o.dilation())[0] == 1 && (*o.dilation())[1] == 1 && o.groups() == 1 &&
                     !o.transposed();
  return plain ? c10::get_if<torch::ExpandingArray<2>>(&o.padding()) : nullptr;
}

// 1x1 without padding: a product per image.
bool PointwiseShape(const torch::nn::detail::ConvNdOptions<2>& o) {
  const auto* pad = PlainConvPadding(o, 1, 1);
  return pad != nullptr && (**pad)[0] == 0 && (**pad)[1] == 0;
}

// (Ba, M, K) x (Bb, K, N) -> (B, M, N) contiguous, Ba and Bb = B or 1 (broadcast), + bias (N) when defined;
// any strides oneDNN takes. Undefined when this build or oneDNN has no kernel for them.
torch::Tensor OnednnProduct(const torch::Tensor& a, const torch::Tensor& b, const torch::Tensor& bias);

// The tensors a derived weight (transformed, stacked, folded) was made from: their storages (held,
// so that a new tensor cannot take an old one's address; set_data swaps it) and version counters
// (in-place updates bump them). Undefined tensors count as themselves.
class Sources {
 public:
  bool Match(std::initializer_list<const torch::Tensor*> ts) const {
    if (ts.size() != storages_.size()) return false;
    size_t i = 0;
    for (const torch::Tensor* t : ts) {
      const bool same = t->defined() ? storages_[i].is_alias_of(t->storage()) && versions_[i] == Version(*t)
                                     : versions_[i] == -1;
      if (!same) return false;
      ++i;
    }
    return true;
  }
  void Record(std::initializer_list<const torch::Tensor*> ts) {
    storages_.clear();
    versions_.clear();
    for (const torch::Tensor* t : ts) {
      storages_.push_back(t->defined() ? t->storage() : c10::Storage());
      versions_.push_back(t->defined() ? Version(*t) : -1);
    }
  }

 private:
  static int64_t Version(const torch::Tensor& t) { return static_cast<int64_t>(t._version()); }
  std::vector<c10::Storage> storages_;
  std::vector<int64_t> versions_;
};

// 3x3 with zero padding: what the Winograd primitive computes.
bool WinogradShape(const torch::nn::detail::ConvNdOptions<2>& o) {
  return PlainConvPadding(o, 3, 3) != nullptr && c10::holds_alternative<torch::enumtype::kZeros>(o.padding_mode());
}

// 1x5 with padding (0, 2) or 5x1 with padding (2, 0), zeros: what Winograd1dConv computes. The axis,
// else nullopt.
std::optional<Winograd1dAxis> Winograd1dShape(const torch::nn::detail::ConvNdOptions<2>& o) {
  if (!c10::holds_alternative<torch::enumtype::kZeros>(o.padding_mode())) return std::nullopt;
  const auto* across = PlainConvPadding(o, 1, 5);
  if (across != nullptr && (**across)[0] == 0 && (**across)[1] == 2) return Winograd1dAxis::kWidth;
  const auto* down = PlainConvPadding(o, 5, 1);
  if (down != nullptr && (**down)[0] == 2 && (**down)[1] == 0) return Winograd1dAxis::kHeight;
  return std::nullopt;
}

}  // namespace

// The fast forward (oneDNN) of a convolution with these options, weight and bias, or undefined
// where no fast path applies. `cache` keeps what it made for them.
torch::Tensor FastConvolution(const torch::nn::detail::ConvNdOptions<2>& options, const torch::Tensor& weight,
                              const torch::Tensor& bias, FastConvCache& cache, const torch::Tensor& input);

bool FastPathFor(const torch::Tensor& t) {
  return FastNumerics() && !torch::GradMode::is_enabled() && !at::autocast::is_cpu_enabled() && t.defined() &&
         t.device().is_cpu() && t.scalar_type() == torch::kFloat;
}

int64_t WinogradForwardCount() { return g_winograd_forwards.load(); }
int64_t OnednnMatmulCount() { return g_onednn_products.load(); }

torch::Tensor Matmul(const torch::Tensor& a, const torch::Tensor& b) {
  if (!FastPathFor(a) || !FastPathFor(b) || a.dim() < 2 || b.dim() < 2 || a.numel() == 0 || b.numel() == 0 ||
      a.size(-1) != b.size(-2) ||
      (b.dim() > 2 && a.sizes().slice(0, a.dim() - 2) != b.sizes().slice(0, b.dim() - 2))) {
    return torch::matmul(a, b);
  }
  const int64_t m = a.size(-2), k = a.size(-1), n = b.size(-1);
  const torch::Tensor out = OnednnProduct(a.reshape({-1, m, k}), b.dim() == 2 ? b.unsqueeze(0) : b.reshape({-1, k, n}), {});
  if (!out.defined()) return torch::matmul(a, b);
  std::vector<int64_t> sizes(a.sizes().begin(), a.sizes().end());
  sizes.back() = n;
  return out.view(sizes);
}

namespace {
// oneDNN's x @ weight^T + bias, or undefined where the fast path does not apply.
torch::Tensor FastLinear(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias) {
  if (!FastPathFor(x) || !FastPathFor(weight) || x.dim() < 2 || weight.dim() != 2 || x.size(-1) != weight.size(1) ||
      x.numel() == 0 || (bias.defined() && !FastPathFor(bias))) {
    return torch::Tensor();
  }
  const torch::Tensor out = OnednnProduct(x.reshape({1, -1, weight.size(1)}), weight.t().unsqueeze(0), bias);
  if (!out.defined()) return out;
  std::vector<int64_t> sizes(x.sizes().begin(), x.sizes().end());
  sizes.back() = weight.size(0);
  return out.view(sizes);
}
}  // namespace

torch::Tensor LinearProduct(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias) {
  const torch::Tensor out = FastLinear(x, weight, bias);
  return out.defined() ? out : torch::linear(x, weight, bias);
}

torch::Tensor LinearImpl::forward(const torch::Tensor& input) {
  const torch::Tensor out = FastLinear(input, weight, bias);
  return out.defined() ? out : torch::nn::LinearImpl::forward(input);
}

#if FA_NETS_HAVE_DNNL

namespace {

using Tag = dnnl::memory::format_tag;
using Dt = dnnl::memory::data_type;

dnnl::engine& Engine() {
  static dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  return engine;
}

// The Winograd primitive for an (n, c, h, w) input, or an error when oneDNN has none for it.
dnnl::convolution_forward::primitive_desc MakePrimitiveDesc(int64_t n, int64_t c, int64_t h, int64_t w, int64_t k,
                                                            int64_t pad_h, int64_t pad_w, bool bias) {
  const dnnl::memory::dims src{n, c, h, w}, weights{k, c, 3, 3}, dst{n, k, h + 2 * pad_h - 2, w + 2 * pad_w - 2};
  const dnnl::memory::desc src_md(src, Dt::f32, Tag::any), weights_md(weights, Dt::f32, Tag::any),
      dst_md(dst, Dt::f32, Tag::any), bias_md = bias ? dnnl::memory::desc({k}, Dt::f32, Tag::x) : dnnl::memory::desc();
  const dnnl::convolution_forward::desc desc(dnnl::prop_kind::forward_inference, dnnl::algorithm::convolution_winograd,
                                             src_md, weights_md, bias_md, dst_md, {1, 1}, {pad_h, pad_w},
                                             {pad_h, pad_w});
  dnnl::primitive_attr attr;
  attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);  // concurrent calls each bring their own
  return dnnl::convolution_forward::primitive_desc(desc, attr, Engine());
}

// A torch-owned buffer of `bytes` (the networks' allocator and memory policy serve it).
torch::Tensor Buffer(size_t bytes) { return torch::empty({static_cast<int64_t>(std::max<size_t>(bytes, 1))}, torch::kUInt8); }

// A 3-D tensor's dims and strides; the stride of a batch of one (which torch leaves at whatever an
// unsqueeze made it) is set to the matrix size, so that oneDNN sees a plain layout.
dnnl::memory::desc PlainDesc(const torch::Tensor& t) {
  dnnl::memory::dims strides(t.strides().begin(), t.strides().end());
  if (t.size(0) == 1) strides[0] = t.size(1) * t.size(2);
  return dnnl::memory::desc(dnnl::memory::dims(t.sizes().begin(), t.sizes().end()), Dt::f32, strides);
}

torch::Tensor OnednnProduct(const torch::Tensor& a, const torch::Tensor& b, const torch::Tensor& bias) {
  if (a.numel() == 0 || b.numel() == 0) return torch::Tensor();
  RECORD_FUNCTION("fa::onednn_matmul", std::vector<c10::IValue>());
  const int64_t batch = std::max(a.size(0), b.size(0)), m = a.size(1), n = b.size(2);
  torch::Tensor out = torch::empty({batch, m, n}, a.options());
  const torch::Tensor bias3 = bias.defined() ? bias.contiguous().view({1, 1, n}) : torch::Tensor();
  dnnl::matmul::primitive_desc pd;
  try {
    dnnl::primitive_attr attr;
    attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
    const dnnl::matmul::desc desc = bias3.defined()
                                        ? dnnl::matmul::desc(PlainDesc(a), PlainDesc(b), PlainDesc(bias3), PlainDesc(out))
                                        : dnnl::matmul::desc(PlainDesc(a), PlainDesc(b), PlainDesc(out));
    pd = dnnl::matmul::primitive_desc(desc, attr, Engine());
  } catch (const dnnl::error&) {
    return torch::Tensor();
  }
  // oneDNN's reference kernel takes any layout but is many times slower than LibTorch's product.
  if (std::string(pd.impl_info_str()).find("ref") != std::string::npos) return torch::Tensor();
  torch::Tensor scratch = Buffer(pd.scratchpad_desc().get_size());
  std::unordered_map<int, dnnl::memory> args{
      {DNNL_ARG_SRC, dnnl::memory(pd.src_desc(), Engine(), a.data_ptr())},
      {DNNL_ARG_WEIGHTS, dnnl::memory(pd.weights_desc(), Engine(), b.data_ptr())},
      {DNNL_ARG_DST, dnnl::memory(pd.dst_desc(), Engine(), out.data_ptr())},
      {DNNL_ARG_SCRATCHPAD, dnnl::memory(pd.scratchpad_desc(), Engine(), scratch.data_ptr())}};
  if (bias3.defined()) args.emplace(DNNL_ARG_BIAS, dnnl::memory(pd.bias_desc(), Engine(), bias3.data_ptr()));
  dnnl::stream stream(Engine());
  dnnl::matmul(pd).execute(stream, args);
  stream.wait();
  g_onednn_products.fetch_add(1);
  return out;
}

}  // namespace

bool OnednnAvailable() { return true; }

struct FastConvCache {
  struct Entry {
    bool supported = false;
    dnnl::convolution_forward::primitive_desc pd;
    dnnl::convolution_forward conv;
    dnnl::memory::desc user_src, user_dst;  // NCHW, as the torch tensors
    std::optional<dnnl::reorder> to_src, from_dst;  // unset when the primitive takes NCHW as it is
    torch::Tensor weights;                          // in the primitive's (transformed) layout
    Sources weights_from;                           // the module's weight they were made from
  };
  // At most this many input shapes per module (each holds its own transformed weights, about 4x the
  // weights): a new shape beyond it starts the cache afresh.
  static constexpr size_t kMaxShapes = 4;
  std::mutex mutex;
  std::map<std::array<int64_t, 6>, std::shared_ptr<Entry>> entries;  // (n, c, h, w, k, bias)
  // 1x5 and 5x1 kernels: the F(4, 5) weights (any input shape) and what they were made from.
  torch::Tensor weights_1d;
  Sources weights_1d_from;
};

bool WinogradAvailable() {
  static const bool available = [] {
    try {
      MakePrimitiveDesc(1, 64, 32, 32, 64, 1, 1, true);
      return true;
    } catch (const dnnl::error&) {
      return false;
    }
  }();
  return available;
}

torch::Tensor FastConvolution(const torch::nn::detail::ConvNdOptions<2>& options, const torch::Tensor& weight,
                              const torch::Tensor& bias, FastConvCache& cache, const torch::Tensor& input) {
  if (FastPathFor(input) && FastPathFor(weight) && input.dim() == 4 && input.size(1) == weight.size(1) &&
      PointwiseShape(options)) {  // a 1x1 convolution is W (K, C) x x (C, HW) per image
    const int64_t n = input.size(0), h = input.size(2), w = input.size(3), k = weight.size(0);
    torch::Tensor out = OnednnProduct(weight.reshape({1, k, weight.size(1)}), input.reshape({n, input.size(1), h * w}), {});
    if (out.defined()) {
      if (bias.defined()) out.add_(bias.view({1, k, 1}));
      return out.view({n, k, h, w});
    }
  }
  const std::optional<Winograd1dAxis> axis = Winograd1dShape(options);
  if (axis && FastPathFor(input) && FastPathFor(weight) && input.dim() == 4 && input.size(1) == weight.size(1) &&
      (!bias.defined() || FastPathFor(bias))) {
    torch::Tensor weights;
    {
      std::lock_guard<std::mutex> lock(cache.mutex);
      if (!cache.weights_1d.defined() || !cache.weights_1d_from.Match({&weight})) {
        cache.weights_1d = Winograd1dWeights(weight);
        cache.weights_1d_from.Record({&weight});
      }
      weights = cache.weights_1d;
    }
    g_winograd_forwards.fetch_add(1);
    return Winograd1dConv(input, weights, bias, *axis);
  }
  if (!FastPathFor(input) || !FastPathFor(weight) || input.dim() != 4 || !WinogradShape(options) ||
      !WinogradAvailable()) {
    return torch::Tensor();
  }
  const auto& pad = c10::get<torch::ExpandingArray<2>>(options.padding());
  const int64_t n = input.size(0), c = input.size(1), h = input.size(2), w = input.size(3), k = weight.size(0);
  // oneDNN's Winograd on fewer than 16 input channels is slower than the direct convolution
  // (3x3, 8 -> 8 channels at 184x248, RAFT-small's encoder: 1.35 against 1.03 ms on 1 thread).
  if (c != weight.size(1) || c < 16 || h + 2 * (*pad)[0] < 3 || w + 2 * (*pad)[1] < 3) return torch::Tensor();
  const bool has_bias = bias.defined();

  std::shared_ptr<FastConvCache::Entry> entry;
  torch::Tensor weights;
  {
    std::lock_guard<std::mutex> lock(cache.mutex);
    const std::array<int64_t, 6> key{n, c, h, w, k, has_bias ? 1 : 0};
    if (cache.entries.size() >= FastConvCache::kMaxShapes && !cache.entries.count(key)) {
      cache.entries.clear();
    }
    auto& slot = cache.entries[key];
    if (!slot) {
      slot = std::make_shared<FastConvCache::Entry>();
      try {
        slot->pd = MakePrimitiveDesc(n, c, h, w, k, (*pad)[0], (*pad)[1], has_bias);
        slot->conv = dnnl::convolution_forward(slot->pd);
        slot->user_src = dnnl::memory::desc({n, c, h, w}, Dt::f32, Tag::nchw);
        slot->user_dst = dnnl::memory::desc(slot->pd.dst_desc().dims(), Dt::f32, Tag::nchw);
        if (slot->pd.src_desc() != slot->user_src) {
          slot->to_src = dnnl::reorder(dnnl::reorder::primitive_desc(Engine(), slot->user_src, Engine(), slot->pd.src_desc()));
        }
        if (slot->pd.dst_desc() != slot->user_dst) {
          slot->from_dst = dnnl::reorder(dnnl::reorder::primitive_desc(Engine(), slot->pd.dst_desc(), Engine(), slot->user_dst));
        }
        slot->supported = true;
      } catch (const dnnl::error&) {
        slot->supported = false;  // no Winograd kernel for this shape: LibTorch's path from now on
      }
    }
    entry = slot;
    if (entry->supported && !entry->weights_from.Match({&weight})) {
      const torch::Tensor plain = weight.contiguous();
      torch::Tensor transformed = Buffer(entry->pd.weights_desc().get_size());
      const dnnl::memory::desc user_weights({k, c, 3, 3}, Dt::f32, Tag::oihw);
      dnnl::memory from(user_weights, Engine(), plain.data_ptr()), to(entry->pd.weights_desc(), Engine(), transformed.data_ptr());
      dnnl::stream stream(Engine());
      dnnl::reorder(from, to).execute(stream, from, to);
      stream.wait();
      entry->weights = transformed;
      entry->weights_from.Record({&weight});
    }
    weights = entry->weights;
  }
  if (!entry->supported) return torch::Tensor();

  RECORD_FUNCTION("fa::winograd_conv", std::vector<c10::IValue>());
  const torch::Tensor x = input.contiguous();
  const torch::Tensor b = has_bias ? bias.contiguous() : torch::Tensor();
  const auto dst_dims = entry->pd.dst_desc().dims();
  torch::Tensor out = torch::empty({dst_dims[0], dst_dims[1], dst_dims[2], dst_dims[3]}, input.options());
  dnnl::stream stream(Engine());
  dnnl::memory user_src(entry->user_src, Engine(), x.data_ptr()), user_dst(entry->user_dst, Engine(), out.data_ptr());
  torch::Tensor src_buffer, dst_buffer;
  dnnl::memory src = user_src, dst = user_dst;
  if (entry->to_src) {
    src_buffer = Buffer(entry->pd.src_desc().get_size());
    src = dnnl::memory(entry->pd.src_desc(), Engine(), src_buffer.data_ptr());
    entry->to_src->execute(stream, user_src, src);
  }
  if (entry->from_dst) {
    dst_buffer = Buffer(entry->pd.dst_desc().get_size());
    dst = dnnl::memory(entry->pd.dst_desc(), Engine(), dst_buffer.data_ptr());
  }
  torch::Tensor scratch = Buffer(entry->pd.scratchpad_desc().get_size());
  std::unordered_map<int, dnnl::memory> args{
      {DNNL_ARG_SRC, src},
      {DNNL_ARG_WEIGHTS, dnnl::memory(entry->pd.weights_desc(), Engine(), weights.data_ptr())},
      {DNNL_ARG_DST, dst},
      {DNNL_ARG_SCRATCHPAD, dnnl::memory(entry->pd.scratchpad_desc(), Engine(), scratch.data_ptr())}};
  if (has_bias) args.emplace(DNNL_ARG_BIAS, dnnl::memory(entry->pd.bias_desc(), Engine(), b.data_ptr()));
  entry->conv.execute(stream, args);
  if (entry->from_dst) entry->from_dst->execute(stream, dst, user_dst);
  stream.wait();
  g_winograd_forwards.fetch_add(1);
  return out;
}

#else  // no oneDNN in this build: LibTorch's convolution always

struct FastConvCache {};
bool WinogradAvailable() { return false; }
bool OnednnAvailable() { return false; }
namespace {
torch::Tensor OnednnProduct(const torch::Tensor&, const torch::Tensor&, const torch::Tensor&) { return torch::Tensor(); }
}  // namespace
torch::Tensor FastConvolution(const torch::nn::detail::ConvNdOptions<2>&, const torch::Tensor&, const torch::Tensor&,
                              FastConvCache&, const torch::Tensor&) {
  (void)WinogradShape;
  (void)PointwiseShape;
  (void)Winograd1dShape;
  return torch::Tensor();
}

#endif

std::shared_ptr<FastConvCache> NewFastConvCache() { return std::make_shared<FastConvCache>(); }

torch::Tensor Conv2dImpl::forward(const torch::Tensor& input) {
  const torch::Tensor out = FastConvolution(options, weight, bias, *cache_, input);
  return out.defined() ? out : torch::nn::Conv2dImpl::forward(input);
}

namespace {
// Same input, same geometry: the pair can be one convolution of the stacked weights.
bool SameGeometry(const torch::nn::detail::ConvNdOptions<2>& a, const torch::nn::detail::ConvNdOptions<2>& b) {
  return a.in_channels() == b.in_channels() && *a.kernel_size() == *b.kernel_size() && *a.stride() == *b.stride() &&
         *a.dilation() == *b.dilation() && a.groups() == b.groups() && a.transposed() == b.transposed() &&
         a.padding_mode().index() == b.padding_mode().index() && a.padding().index() == b.padding().index() &&
         c10::get_if<torch::ExpandingArray<2>>(&a.padding()) != nullptr &&
         **c10::get_if<torch::ExpandingArray<2>>(&a.padding()) == **c10::get_if<torch::ExpandingArray<2>>(&b.padding());
}
}  // namespace

struct ConvPair::State {
  std::mutex mutex;
  torch::Tensor weight, bias;  // stacked: a's output channels, then b's
  Sources sources;             // a's and b's weights and biases
  std::shared_ptr<FastConvCache> cache;
};

ConvPair::ConvPair() : state_(std::make_shared<State>()) { state_->cache = NewFastConvCache(); }

std::pair<torch::Tensor, torch::Tensor> ConvPair::operator()(Conv2dImpl& a, Conv2dImpl& b, const torch::Tensor& x) {
  const bool stackable = FastPathFor(x) && FastPathFor(a.weight) && FastPathFor(b.weight) &&
                         a.bias.defined() == b.bias.defined() && SameGeometry(a.options, b.options);
  if (stackable) {
    torch::Tensor weight, bias;
    std::shared_ptr<FastConvCache> cache;
    {
      std::lock_guard<std::mutex> lock(state_->mutex);
      State& st = *state_;
      if (!st.weight.defined() || !st.sources.Match({&a.weight, &b.weight, &a.bias, &b.bias})) {
        st.weight = torch::cat({a.weight, b.weight}, 0);
        st.bias = a.bias.defined() ? torch::cat({a.bias, b.bias}, 0) : torch::Tensor();
        st.sources.Record({&a.weight, &b.weight, &a.bias, &b.bias});
      }
      weight = st.weight;
      bias = st.bias;
      cache = st.cache;
    }
    // The geometry is a's; the cache sees a new stacked weight by its storage. Outside the lock:
    // concurrent forwards run at once, as Conv2d's do.
    const torch::Tensor out = FastConvolution(a.options, weight, bias, *cache, x);
    if (out.defined()) {
      const int64_t ka = a.weight.size(0);
      return {out.narrow(1, 0, ka), out.narrow(1, ka, out.size(1) - ka)};
    }
  }
  return {a.forward(x), b.forward(x)};
}

struct ConvBatchNorm::State {
  std::mutex mutex;
  torch::Tensor weight, bias;  // folded
  Sources sources;             // the convolution's weight and bias, the norm's four tensors
  std::shared_ptr<FastConvCache> cache;
};

ConvBatchNorm::ConvBatchNorm() : state_(std::make_shared<State>()) { state_->cache = NewFastConvCache(); }

torch::Tensor ConvBatchNorm::operator()(Conv2dImpl& conv, torch::nn::BatchNorm2dImpl& bn, const torch::Tensor& x) {
  const auto& bo = bn.options;
  const bool foldable = FastPathFor(x) && FastPathFor(conv.weight) && !bn.is_training() && bo.affine() &&
                        bo.track_running_stats() && !conv.options.transposed() &&
                        c10::get_if<torch::ExpandingArray<2>>(&conv.options.padding()) != nullptr &&
                        c10::holds_alternative<torch::enumtype::kZeros>(conv.options.padding_mode()) &&
                        FastPathFor(bn.weight) && FastPathFor(bn.running_var);
  if (!foldable) return bn.forward(conv.forward(x));
  torch::Tensor weight, bias;
  std::shared_ptr<FastConvCache> cache;
  {
    std::lock_guard<std::mutex> lock(state_->mutex);
    State& st = *state_;
    const std::initializer_list<const torch::Tensor*> from{&conv.weight, &conv.bias, &bn.weight,
                                                          &bn.bias, &bn.running_mean, &bn.running_var};
    if (!st.weight.defined() || !st.sources.Match(from)) {
      // In double, then rounded once: w * g / sqrt(var + eps), (b - mean) * g / sqrt(var + eps) + beta.
      const torch::Tensor scale = bn.weight.to(torch::kFloat64) / (bn.running_var.to(torch::kFloat64) + bo.eps()).sqrt();
      const torch::Tensor b0 = conv.bias.defined() ? conv.bias.to(torch::kFloat64) : torch::zeros_like(scale);
      st.weight = (conv.weight.to(torch::kFloat64) * scale.view({-1, 1, 1, 1})).to(torch::kFloat32).contiguous();
      st.bias = ((b0 - bn.running_mean.to(torch::kFloat64)) * scale + bn.bias.to(torch::kFloat64)).to(torch::kFloat32);
      st.sources.Record(from);
    }
    weight = st.weight;
    bias = st.bias;
    cache = st.cache;
  }
  const torch::Tensor out = FastConvolution(conv.options, weight, bias, *cache, x);
  if (out.defined()) return out;
  // No oneDNN kernel for this geometry (a strided or 7x7 convolution): LibTorch's, of the folded weights.
  const auto& o = conv.options;
  return torch::conv2d(x, weight, bias, *o.stride(), **c10::get_if<torch::ExpandingArray<2>>(&o.padding()), *o.dilation(),
                       o.groups());
}

torch::Tensor InstanceNorm(torch::nn::InstanceNorm2dImpl& m, const torch::Tensor& input) {
  const auto& options = m.options;
  if (!FastPathFor(input) || input.dim() != 4 || options.affine() || options.track_running_stats() ||
      input.size(2) * input.size(3) < 2) {
    return m.forward(input);
  }
  RECORD_FUNCTION("fa::instance_norm", std::vector<c10::IValue>());
  const torch::Tensor x = input.contiguous();
  torch::Tensor out = torch::empty_like(x);
  const int64_t planes = x.size(0) * x.size(1);
  const double eps_all = options.eps();
  at::parallel_for(0, planes, 1, [&](int64_t begin, int64_t end) {
    const int64_t hw = x.size(2) * x.size(3);  // this thread's own copies (parallel.h)
    const double eps = eps_all;
    const float* xp = x.data_ptr<float>();
    float* op = out.data_ptr<float>();
    constexpr int kLanes = 16;  // independent sums: vectorised, and pairwise-like in their error
    for (int64_t p = begin; p < end; ++p) {
      const float* src = xp + p * hw;
      float* dst = op + p * hw;
      float acc[kLanes] = {};
      int64_t i = 0;
      for (; i + kLanes <= hw; i += kLanes)
        for (int j = 0; j < kLanes; ++j) acc[j] += src[i + j];
      double sum = 0;
      for (int j = 0; j < kLanes; ++j) sum += acc[j];
      for (; i < hw; ++i) sum += src[i];
      const float mean = static_cast<float>(sum / static_cast<double>(hw));
      float sq[kLanes] = {};
      for (i = 0; i + kLanes <= hw; i += kLanes)
        for (int j = 0; j < kLanes; ++j) sq[j] += (src[i + j] - mean) * (src[i + j] - mean);
      double ss = 0;
      for (int j = 0; j < kLanes; ++j) ss += sq[j];
      for (; i < hw; ++i) ss += static_cast<double>(src[i] - mean) * (src[i] - mean);
      const float rstd = static_cast<float>(1.0 / std::sqrt(ss / static_cast<double>(hw) + eps));  // biased, as PyTorch
      for (i = 0; i < hw; ++i) dst[i] = (src[i] - mean) * rstd;
    }
  });
  return out;
}

}  // namespace fa::nets
