#include "flowanything/nets/conv2d.h"

#include "flowanything/nets/numerics.h"

#include <torch/torch.h>

#include <array>
#include <atomic>
#include <map>
#include <mutex>
#include <optional>
#include <unordered_map>

#if FA_NETS_HAVE_DNNL
#include <oneapi/dnnl/dnnl.hpp>
#endif

namespace fa::nets {
namespace {

std::atomic<int64_t> g_winograd_forwards{0};

// The options that the Winograd path computes exactly as LibTorch's convolution would.
bool WinogradShape(const torch::nn::detail::ConvNdOptions<2>& o) {
  const auto* pad = c10::get_if<torch::ExpandingArray<2>>(&o.padding());
  return pad != nullptr && (*o.kernel_size())[0] == 3 && (*o.kernel_size())[1] == 3 && (*o.stride())[0] == 1 &&
         (*o.stride())[1] == 1 && (*o.dilation())[0] == 1 && (*o.dilation())[1] == 1 && o.groups() == 1 &&
         !o.transposed() && c10::holds_alternative<torch::enumtype::kZeros>(o.padding_mode());
}

}  // namespace

int64_t WinogradForwardCount() { return g_winograd_forwards.load(); }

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

}  // namespace

struct Conv2dImpl::WinogradCache {
  struct Entry {
    bool supported = false;
    dnnl::convolution_forward::primitive_desc pd;
    dnnl::convolution_forward conv;
    dnnl::memory::desc user_src, user_dst;  // NCHW, as the torch tensors
    std::optional<dnnl::reorder> to_src, from_dst;  // unset when the primitive takes NCHW as it is
    torch::Tensor weights;                          // in the primitive's (transformed) layout
    const void* weights_of = nullptr;               // the weight tensor they were made from,
    const void* weights_data = nullptr;             // its storage (set_data swaps it)
    int64_t weights_version = -1;                   // and its version (in-place updates bump it)
  };
  std::mutex mutex;
  std::map<std::array<int64_t, 4>, std::shared_ptr<Entry>> entries;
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

torch::Tensor Conv2dImpl::forward(const torch::Tensor& input) {
  if (!FastNumerics() || torch::GradMode::is_enabled() || !input.device().is_cpu() ||
      input.scalar_type() != torch::kFloat || input.dim() != 4 || !weight.device().is_cpu() ||
      weight.scalar_type() != torch::kFloat || !WinogradShape(options) || !WinogradAvailable()) {
    return torch::nn::Conv2dImpl::forward(input);
  }
  const auto& pad = c10::get<torch::ExpandingArray<2>>(options.padding());
  const int64_t n = input.size(0), c = input.size(1), h = input.size(2), w = input.size(3), k = weight.size(0);
  if (c != weight.size(1) || h + 2 * (*pad)[0] < 3 || w + 2 * (*pad)[1] < 3) return torch::nn::Conv2dImpl::forward(input);
  const bool has_bias = bias.defined();

  std::shared_ptr<WinogradCache::Entry> entry;
  torch::Tensor weights;
  {
    if (!winograd_) winograd_ = std::make_shared<WinogradCache>();
    std::lock_guard<std::mutex> lock(winograd_->mutex);
    auto& slot = winograd_->entries[{n, c, h, w}];
    if (!slot) {
      slot = std::make_shared<WinogradCache::Entry>();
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
    if (entry->supported && (entry->weights_of != weight.unsafeGetTensorImpl() || entry->weights_data != weight.data_ptr() ||
                             entry->weights_version != static_cast<int64_t>(weight._version()))) {
      const torch::Tensor plain = weight.contiguous();
      torch::Tensor transformed = Buffer(entry->pd.weights_desc().get_size());
      const dnnl::memory::desc user_weights({k, c, 3, 3}, Dt::f32, Tag::oihw);
      dnnl::memory from(user_weights, Engine(), plain.data_ptr()), to(entry->pd.weights_desc(), Engine(), transformed.data_ptr());
      dnnl::stream stream(Engine());
      dnnl::reorder(from, to).execute(stream, from, to);
      stream.wait();
      entry->weights = transformed;
      entry->weights_of = weight.unsafeGetTensorImpl();
      entry->weights_data = weight.data_ptr();
      entry->weights_version = static_cast<int64_t>(weight._version());
    }
    weights = entry->weights;
  }
  if (!entry->supported) return torch::nn::Conv2dImpl::forward(input);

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
  if (has_bias) args.emplace(DNNL_ARG_BIAS, dnnl::memory(dnnl::memory::desc({k}, Dt::f32, Tag::x), Engine(), b.data_ptr()));
  entry->conv.execute(stream, args);
  if (entry->from_dst) entry->from_dst->execute(stream, dst, user_dst);
  stream.wait();
  g_winograd_forwards.fetch_add(1);
  return out;
}

#else  // no oneDNN in this build: LibTorch's convolution always

struct Conv2dImpl::WinogradCache {};
bool WinogradAvailable() { return false; }
torch::Tensor Conv2dImpl::forward(const torch::Tensor& input) {
  (void)WinogradShape;
  return torch::nn::Conv2dImpl::forward(input);
}

#endif

}  // namespace fa::nets
