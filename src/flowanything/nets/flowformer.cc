// FlowFormer++ (percostformer3 + GMA). Module registration follows the official __init__ order so
// that ModuleStateDict() lists the keys in the official state-dict order. The forward mirrors the
// official op sequence (including its reshapes/permutes and einsum equations) so that the results
// agree with the reference to float rounding.
#include "flowanything/nets/layers.h"
#include "flowanything/nets/flowformer.h"
#include "flowanything/nets/sep_conv_gru.h"

#include <torch/nn/functional/padding.h>
#include <torch/nn/functional/vision.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>

namespace fa::nets {

namespace nn = torch::nn;
namespace F = torch::nn::functional;
using torch::Tensor;

namespace {

Conv2d Conv(int64_t in, int64_t out, int64_t k, int64_t stride = 1, int64_t pad = 0, bool bias = true,
                int64_t groups = 1) {
  return Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(bias).groups(groups));
}
nn::LayerNorm LN(int64_t dim, double eps) { return nn::LayerNorm(nn::LayerNormOptions({dim}).eps(eps)); }

// nn.Linear as PyTorch applies it: at::linear, which for contiguous 3-D input folds the bias into
// the GEMM (addmm). LibTorch's nn::Linear::forward adds the bias after a matmul instead, which
// rounds differently. Under fast numerics oneDNN's product (layers.h). Apply(Conv2d) is the
// module's forward.
Tensor Apply(nn::Linear& l, const Tensor& x) { return LinearProduct(x, l->weight, l->bias); }
Tensor Apply(Conv2d& c, const Tensor& x) { return c->forward(x); }

// LinearPositionEmbeddingSine (attention.py): x (..., 2) with x[..., 0] = column, x[..., 1] = row;
// cat(sin(3.14 x f / 200), cos(3.14 x f / 200), sin(3.14 y f / 200), cos(3.14 y f / 200)) with
// f = 0 .. dim/4 - 1. The literal 3.14 (not pi) and the evaluation order ((3.14 * x) * f) * (1/200)
// are the official ones.
Tensor LinearPosEmb(const Tensor& x, int64_t dim) {
  const Tensor freq = torch::linspace(0, static_cast<double>(dim / 4 - 1), dim / 4, x.options().dtype(torch::kFloat32));
  const double norm = 1.0 / 200;
  const Tensor ax = x.slice(-1, x.size(-1) - 2, x.size(-1) - 1) * 3.14 * freq * norm;
  const Tensor ay = x.slice(-1, x.size(-1) - 1, x.size(-1)) * 3.14 * freq * norm;
  return torch::cat({torch::sin(ax), torch::cos(ax), torch::sin(ay), torch::cos(ay)}, -1);
}

// coords_grid(batch, h, w).view(batch, 2, -1).permute(0, 2, 1): (batch, h*w, 2) with (x, y).
Tensor GridTokens(int64_t batch, int64_t h, int64_t w, const torch::TensorOptions& o) {
  return CoordsGrid(batch, h, w, o).view({batch, 2, -1}).permute({0, 2, 1});
}

// einops 'b i (heads d) -> b heads i d'
Tensor SplitHeads(const Tensor& t, int64_t heads) {
  return t.reshape({t.size(0), t.size(1), heads, t.size(2) / heads}).permute({0, 2, 1, 3});
}
// einops 'b heads n d -> b n (heads d)'
Tensor MergeHeads(const Tensor& t) {
  return t.permute({0, 2, 1, 3}).reshape({t.size(0), t.size(2), t.size(1) * t.size(3)});
}

// attention.py MultiHeadAttention: softmax(q k^T * (dim/heads)^-0.5) v over einsum, per head.
Tensor MultiHeadAttention(const Tensor& q, const Tensor& k, const Tensor& v, int64_t heads) {
  const double scale = std::pow(static_cast<double>(q.size(2)) / static_cast<double>(heads), -0.5);
  const Tensor dots = torch::einsum("bhid,bhjd->bhij", {SplitHeads(q, heads), SplitHeads(k, heads)}) * scale;
  const Tensor attn = torch::softmax(dots, -1);
  return MergeHeads(torch::einsum("bhij,bhjd->bhid", {attn, SplitHeads(v, heads)}));
}

// attention.py BroadMultiHeadAttention with a batch-1 query (the latent tokens) broadcast over the
// batch of keys: 'i (heads d) -> heads i d' for Q, einsum 'hid, bhjd -> bhij'.
Tensor BroadMultiHeadAttention(const Tensor& q, const Tensor& k, const Tensor& v, int64_t heads) {
  const double scale = std::pow(static_cast<double>(q.size(2)) / static_cast<double>(heads), -0.5);
  Tensor dots;
  if (q.size(0) == 1) {
    const Tensor q2 = q.squeeze(0);
    const Tensor qh = q2.reshape({q2.size(0), heads, q2.size(1) / heads}).permute({1, 0, 2});
    dots = torch::einsum("hid,bhjd->bhij", {qh, SplitHeads(k, heads)}) * scale;
  } else {
    dots = torch::einsum("bhid,bhjd->bhij", {SplitHeads(q, heads), SplitHeads(k, heads)}) * scale;
  }
  const Tensor attn = torch::softmax(dots, -1);
  return MergeHeads(torch::einsum("bhij,bhjd->bhid", {attn, SplitHeads(v, heads)}));
}

// Right/bottom zero padding of a (B, H, W, C) token map to multiples of `m` (F.pad(x, (0, 0, 0, pr, 0, pb))).
Tensor PadTokens(const Tensor& x, int64_t pr, int64_t pb) {
  return F::pad(x, F::PadFuncOptions({0, 0, 0, pr, 0, pb}));
}

// softmax(q k^T * scale) v for (B, heads, Nq, D) queries and (B, heads, Nk, D) keys / values. When
// the scores would exceed `max_scores` elements, a chunk of query rows at a time: each row's softmax
// is its own, so only the blocking of the matrix products changes.
Tensor Attend(const Tensor& q, const Tensor& k, const Tensor& v, double scale, int64_t max_scores) {
  const int64_t nq = q.size(-2), per_row = q.numel() / q.size(-1) / nq * k.size(-2);
  auto rows = [&](const Tensor& qs) { return torch::matmul((torch::matmul(qs, k.transpose(-2, -1)) * scale).softmax(-1), v); };
  if (nq * per_row <= max_scores) return rows(q);
  const int64_t chunk = std::max<int64_t>(1, max_scores / per_row);
  std::vector<Tensor> parts;
  for (int64_t i = 0; i < nq; i += chunk) parts.push_back(rows(q.narrow(-2, i, std::min(chunk, nq - i))));
  return torch::cat(parts, -2);
}

constexpr int64_t kNoLimit = std::numeric_limits<int64_t>::max();  // window attentions: small

// The limit on one attention's scores (FlowFormerConfig::max_attention_scores), set on every
// module that attends over a whole image.
struct WholeImageAttention {
  int64_t max_scores = int64_t(1) << 26;
  virtual ~WholeImageAttention() = default;
};

// ------------------------------------------------------------------------------------------------
// timm 0.4.12 twins_svt_large, stages 0 and 1 (`del_layers`)

// timm Mlp: fc2(GELU(fc1 x)) (exact GELU; dropout 0).
struct Mlp : nn::Module {
  nn::Linear fc1{nullptr}, fc2{nullptr};
  Mlp(int64_t dim, int64_t hidden) {
    fc1 = register_module("fc1", nn::Linear(dim, hidden));
    fc2 = register_module("fc2", nn::Linear(hidden, dim));
  }
  Tensor forward(const Tensor& x) { return Apply(fc2, torch::gelu(Apply(fc1, x))); }
};

struct TwinsAttn : nn::Module {
  virtual Tensor forward(const Tensor& x, int64_t h, int64_t w) = 0;
};

// LocallyGroupedAttn (LSA): attention inside ws x ws windows. The token map is zero-padded
// right/bottom to multiples of ws BEFORE the qkv projection, so the padded tokens carry the bias
// as keys and values, unmasked (timm's "forward_padding").
struct LocallyGroupedAttn : TwinsAttn {
  int64_t heads, ws;
  double scale;
  nn::Linear qkv{nullptr}, proj{nullptr};
  LocallyGroupedAttn(int64_t dim, int64_t num_heads, int64_t window) : heads(num_heads), ws(window) {
    scale = std::pow(static_cast<double>(dim / num_heads), -0.5);
    qkv = register_module("qkv", nn::Linear(dim, dim * 3));
    proj = register_module("proj", nn::Linear(dim, dim));
  }
  Tensor forward(const Tensor& x_in, int64_t h, int64_t w) override {
    const int64_t b = x_in.size(0), n = x_in.size(1), c = x_in.size(2);
    Tensor x = x_in.view({b, h, w, c});
    const int64_t pr = (ws - w % ws) % ws, pb = (ws - h % ws) % ws;
    x = PadTokens(x, pr, pb);
    const int64_t hp = x.size(1), wp = x.size(2), gh = hp / ws, gw = wp / ws;
    x = x.reshape({b, gh, ws, gw, ws, c}).transpose(2, 3);
    const Tensor t = Apply(qkv, x)
                         .reshape({b, gh * gw, ws * ws, 3, heads, c / heads})
                         .permute({3, 0, 1, 4, 2, 5});
    const Tensor attn = Attend(t[0], t[1], t[2], scale, kNoLimit).transpose(2, 3).reshape({b, gh, gw, ws, ws, c});
    x = attn.transpose(2, 3).reshape({b, gh * ws, gw * ws, c});
    if (pr > 0 || pb > 0) x = x.slice(1, 0, h).slice(2, 0, w).contiguous();
    x = x.reshape({b, n, c});
    return Apply(proj, x);
  }
};

// GlobalSubSampleAttn (GSA): keys/values from a k x k stride-k convolution of the token map (no
// padding: the map size floors), then LayerNorm (eps 1e-5).
struct GlobalSubSampleAttn : TwinsAttn, WholeImageAttention {
  int64_t heads;
  double scale;
  nn::Linear q{nullptr}, kv{nullptr}, proj{nullptr};
  Conv2d sr{nullptr};
  nn::LayerNorm norm{nullptr};
  GlobalSubSampleAttn(int64_t dim, int64_t num_heads, int64_t sr_ratio) : heads(num_heads) {
    scale = std::pow(static_cast<double>(dim / num_heads), -0.5);
    q = register_module("q", nn::Linear(dim, dim));
    kv = register_module("kv", nn::Linear(dim, dim * 2));
    proj = register_module("proj", nn::Linear(dim, dim));
    sr = register_module("sr", Conv(dim, dim, sr_ratio, sr_ratio));
    norm = register_module("norm", LN(dim, 1e-5));
  }
  Tensor forward(const Tensor& x_in, int64_t h, int64_t w) override {
    const int64_t b = x_in.size(0), n = x_in.size(1), c = x_in.size(2);
    const Tensor qh = Apply(q, x_in).reshape({b, n, heads, c / heads}).permute({0, 2, 1, 3});
    Tensor x = x_in.permute({0, 2, 1}).reshape({b, c, h, w});
    x = sr->forward(x).reshape({b, c, -1}).permute({0, 2, 1});
    x = norm->forward(x);
    const Tensor t = Apply(kv, x).reshape({b, -1, 2, heads, c / heads}).permute({2, 0, 3, 1, 4});
    x = Attend(qh, t[0], t[1], scale, max_scores).transpose(1, 2).reshape({b, n, c});
    return Apply(proj, x);
  }
};

// timm twins Block: x + attn(LN(x)), x + Mlp(LN(x)); LayerNorm eps 1e-6 (twins' norm_layer).
struct TwinsBlock : nn::Module {
  nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  std::shared_ptr<TwinsAttn> attn;
  std::shared_ptr<Mlp> mlp;
  TwinsBlock(int64_t dim, int64_t heads, int64_t sr_ratio, int64_t ws) {
    norm1 = register_module("norm1", LN(dim, 1e-6));
    if (ws == 1) {
      attn = register_module("attn", std::make_shared<GlobalSubSampleAttn>(dim, heads, sr_ratio));
    } else {
      attn = register_module("attn", std::make_shared<LocallyGroupedAttn>(dim, heads, ws));
    }
    norm2 = register_module("norm2", LN(dim, 1e-6));
    mlp = register_module("mlp", std::make_shared<Mlp>(dim, dim * 4));
  }
  Tensor forward(Tensor x, int64_t h, int64_t w) {
    x = x + attn->forward(norm1->forward(x), h, w);
    return x + mlp->forward(norm2->forward(x));
  }
};

// timm twins PatchEmbed: p x p stride-p conv, flatten to tokens, LayerNorm (eps 1e-5).
struct TwinsPatchEmbed : nn::Module {
  Conv2d proj{nullptr};
  nn::LayerNorm norm{nullptr};
  int64_t patch;
  TwinsPatchEmbed(int64_t in, int64_t dim, int64_t p) : patch(p) {
    proj = register_module("proj", Conv(in, dim, p, p));
    norm = register_module("norm", LN(dim, 1e-5));
  }
  Tensor forward(const Tensor& x) { return norm->forward(Apply(proj, x).flatten(2).transpose(1, 2)); }
};

// PosConv (PEG): 3x3 depthwise conv of the token map plus the map itself.
struct PosConv : nn::Module {
  Conv2d conv{nullptr};
  explicit PosConv(int64_t dim) {
    auto seq = register_module("proj", std::make_shared<nn::Module>());
    conv = seq->register_module("0", Conv(dim, dim, 3, 1, 1, true, dim));
  }
  Tensor forward(const Tensor& x, int64_t h, int64_t w) {
    const int64_t b = x.size(0), c = x.size(2);
    const Tensor feat = x.transpose(1, 2).view({b, c, h, w});
    return (conv->forward(feat) + feat).flatten(2).transpose(1, 2);
  }
};

// The timm Twins module ("svt") with stages 2-3 and the head deleted, as FlowFormer's
// twins_svt_large(del_layers=True) leaves it; `norm` (1024) stays but is never used.
struct Twins : nn::Module {
  std::vector<std::shared_ptr<TwinsPatchEmbed>> embeds;
  std::vector<std::vector<std::shared_ptr<TwinsBlock>>> stages;
  std::vector<std::shared_ptr<PosConv>> pegs;
  nn::LayerNorm norm{nullptr};
  Twins() {
    const int64_t dims[2] = {128, 256}, heads[2] = {4, 8}, srs[2] = {8, 4};
    auto patch_embeds = register_module("patch_embeds", nn::ModuleList());
    for (int i = 0; i < 2; ++i) {
      embeds.push_back(std::make_shared<TwinsPatchEmbed>(i == 0 ? 3 : dims[0], dims[i], i == 0 ? 4 : 2));
      patch_embeds->push_back(embeds.back());
    }
    auto blocks = register_module("blocks", nn::ModuleList());
    for (int i = 0; i < 2; ++i) {
      nn::ModuleList stage;
      stages.emplace_back();
      for (int j = 0; j < 2; ++j) {  // wss = 7 for the even blocks (LSA), 1 (GSA) for the odd ones
        stages.back().push_back(std::make_shared<TwinsBlock>(dims[i], heads[i], srs[i], j % 2 == 1 ? 1 : 7));
        stage->push_back(stages.back().back());
      }
      blocks->push_back(stage);
    }
    auto pos_block = register_module("pos_block", nn::ModuleList());
    for (int i = 0; i < 2; ++i) {
      pegs.push_back(std::make_shared<PosConv>(dims[i]));
      pos_block->push_back(pegs.back());
    }
    norm = register_module("norm", LN(1024, 1e-6));
    // timm Twins._init_weights: trunc_normal(std .02) Linear weights (the +-2 bounds are ~100 sigma
    // away: a plain normal), zero biases; LayerNorm 1/0; conv normal(0, sqrt(2 / fan_out)), zero bias.
    torch::NoGradGuard no_grad;
    for (auto& m : modules(/*include_self=*/false)) {
      if (auto* l = m->as<nn::Linear>()) {
        l->weight.normal_(0, .02);
        l->bias.zero_();
      } else if (auto* c = m->as<Conv2d>()) {
        const auto& o = c->options;
        const int64_t fan_out = o.kernel_size()->at(0) * o.kernel_size()->at(1) * o.out_channels() / o.groups();
        c->weight.normal_(0, std::sqrt(2.0 / static_cast<double>(fan_out)));
        c->bias.zero_();
      }
    }
  }
  // FlowFormer's twins_svt_large.forward: per stage patch embed, block 0, PEG, block 1; the token
  // map goes back to (B, C, H, W) after each stage. Returns the 1/8 map (B, 256, H/8, W/8).
  Tensor forward(Tensor x) {
    const int64_t b = x.size(0);
    for (int i = 0; i < 2; ++i) {
      const int64_t p = embeds[i]->patch;
      const int64_t h = x.size(2) / p, w = x.size(3) / p;
      x = embeds[i]->forward(x);
      x = stages[i][0]->forward(x, h, w);
      x = pegs[i]->forward(x, h, w);
      x = stages[i][1]->forward(x, h, w);
      x = x.reshape({b, h, w, -1}).permute({0, 3, 1, 2}).contiguous();
    }
    return x;
  }
};

struct TwinsEncoder : nn::Module {
  std::shared_ptr<Twins> svt;
  TwinsEncoder() { svt = register_module("svt", std::make_shared<Twins>()); }
  Tensor forward(const Tensor& x) { return svt->forward(x); }
};

// ------------------------------------------------------------------------------------------------
// Cost perceiver encoder (encoder.py, crossattentionlayer.py, twins.py *RPEContext)

// PatchEmbed(patch_size 8, "single"): the cost map is zero-padded right/bottom to a multiple of 8,
// three k6/s2/p2 convs (1 -> 16 -> 32 -> 64, ReLU between), cat the 64-dim sine embedding of the
// patch centres (8 * grid + 4), 1x1 -> ReLU -> 1x1, LayerNorm (eps 1e-5) over the tokens.
struct CostPatchEmbed : nn::Module {
  nn::Sequential proj{nullptr}, ffn_with_coord{nullptr};
  nn::LayerNorm norm{nullptr};
  int64_t dim;
  explicit CostPatchEmbed(int64_t embed_dim) : dim(embed_dim) {
    proj = register_module("proj", nn::Sequential(Conv(1, embed_dim / 4, 6, 2, 2), nn::ReLU(),
                                                  Conv(embed_dim / 4, embed_dim / 2, 6, 2, 2), nn::ReLU(),
                                                  Conv(embed_dim / 2, embed_dim, 6, 2, 2)));
    ffn_with_coord = register_module(
        "ffn_with_coord", nn::Sequential(Conv(embed_dim + 64, embed_dim + 64, 1), nn::ReLU(),
                                         Conv(embed_dim + 64, embed_dim + 64, 1)));
    norm = register_module("norm", LN(embed_dim + 64, 1e-5));
  }
  // Returns (B, H3*W3, dim + 64) and sets h3, w3.
  Tensor forward(const Tensor& cost_maps, int64_t& h3, int64_t& w3) {
    const int64_t b = cost_maps.size(0), h = cost_maps.size(2), w = cost_maps.size(3);
    const int64_t pr = (8 - w % 8) % 8, pb = (8 - h % 8) % 8;
    Tensor x = F::pad(cost_maps, F::PadFuncOptions({0, pr, 0, pb}));
    x = proj->forward(x);
    h3 = x.size(2);
    w3 = x.size(3);
    const Tensor coord = (CoordsGrid(b, h3, w3, x.options()) * 8 + 8 / 2.0).view({b, 2, -1}).permute({0, 2, 1});
    const Tensor enc = LinearPosEmb(coord, 64).permute({0, 2, 1}).view({b, -1, h3, w3});
    x = ffn_with_coord->forward(torch::cat({x, enc}, 1));
    return norm->forward(x.flatten(2).transpose(1, 2));
  }
};

// The ffn of the attention layers: Linear -> GELU -> Dropout(0) -> Linear -> Dropout(0), keys
// ffn.0 and ffn.3.
struct Ffn {
  nn::Linear fc0{nullptr}, fc3{nullptr};
  void Register(nn::Module& owner, int64_t dim) {
    auto holder = owner.register_module("ffn", std::make_shared<nn::Module>());
    fc0 = holder->register_module("0", nn::Linear(dim, dim));
    fc3 = holder->register_module("3", nn::Linear(dim, dim));
  }
  Tensor operator()(const Tensor& x) { return Apply(fc3, torch::gelu(Apply(fc0, x))); }
};

// crossattentionlayer.CrossAttentionLayer: the latent tokens (LN-normed query, un-normed
// shortcut) attend to the cost patches (keys not normed), 8 heads.
struct LatentCrossAttention : nn::Module {
  nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  nn::Linear q{nullptr}, k{nullptr}, v{nullptr}, proj{nullptr};
  Ffn ffn;
  LatentCrossAttention(int64_t qk_dim, int64_t v_dim, int64_t query_dim, int64_t tgt_dim) {
    norm1 = register_module("norm1", LN(query_dim, 1e-5));
    norm2 = register_module("norm2", LN(query_dim, 1e-5));
    q = register_module("q", nn::Linear(query_dim, qk_dim));
    k = register_module("k", nn::Linear(tgt_dim, qk_dim));
    v = register_module("v", nn::Linear(tgt_dim, v_dim));
    proj = register_module("proj", nn::Linear(v_dim, query_dim));
    ffn.Register(*this, query_dim);
  }
  Tensor forward(const Tensor& query, const Tensor& tgt) {
    const Tensor qn = norm1->forward(query);
    Tensor x = BroadMultiHeadAttention(Apply(q, qn), Apply(k, tgt), Apply(v, tgt), 8);
    x = query + Apply(proj, x);
    return x + ffn(norm2->forward(x));
  }
};

// encoder.SelfAttentionLayer over the 8 latent tokens of each source pixel.
struct SelfAttentionLayer : nn::Module {
  nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  nn::Linear q{nullptr}, k{nullptr}, v{nullptr}, proj{nullptr};
  Ffn ffn;
  explicit SelfAttentionLayer(int64_t dim) {
    norm1 = register_module("norm1", LN(dim, 1e-5));
    norm2 = register_module("norm2", LN(dim, 1e-5));
    q = register_module("q", nn::Linear(dim, dim));
    k = register_module("k", nn::Linear(dim, dim));
    v = register_module("v", nn::Linear(dim, dim));
    proj = register_module("proj", nn::Linear(dim, dim));
    ffn.Register(*this, dim);
  }
  Tensor forward(const Tensor& in) {
    const Tensor xn = norm1->forward(in);
    Tensor x = MultiHeadAttention(Apply(q, xn), Apply(k, xn), Apply(v, xn), 8);
    x = in + Apply(proj, x);
    return x + ffn(norm2->forward(x));
  }
};

// context (B0, 256, H, W) -> context_proj over channels -> (B, H, W, vert_c_dim), B = B0 * tokens.
// The official code (at c33de90) repeats each image's context for its tokens: unsqueeze(1),
// repeat(1, B // B0, 1, 1, 1), reshape(B, -1, H*W), so row b * tokens + t gets image b, matching
// the image-major order of the token rows. (An older revision repeated the whole batch instead,
// which pairs rows with the wrong image for B0 > 1.)
Tensor ProjectContext(const Tensor& context, nn::Linear& context_proj, int64_t b, int64_t h, int64_t w) {
  Tensor c = context.unsqueeze(1).repeat({1, b / context.size(0), 1, 1, 1});
  c = c.reshape({b, -1, h * w}).permute({0, 2, 1});
  c = Apply(context_proj, c);
  return c.view({b, h, w, -1});
}

// The vertical attentions' inputs: the (B, H, W, C) token map and cat(map, projected context) for
// q and k, both zero-padded right/bottom to multiples of m (pr, pb: the padding).
struct ContextTokens {
  Tensor x, xqk;
  int64_t pr, pb;
};
ContextTokens PadWithContext(const Tensor& x_in, const Tensor& context, nn::Linear& context_proj, int64_t h, int64_t w,
                             int64_t m) {
  const int64_t b = x_in.size(0), c = x_in.size(2);
  const Tensor x = x_in.view({b, h, w, c});
  const Tensor xqk = torch::cat({x, ProjectContext(context, context_proj, b, h, w)}, -1);
  const int64_t pr = (m - w % m) % m, pb = (m - h % m) % m;
  return {PadTokens(x, pr, pb), PadTokens(xqk, pr, pb), pr, pb};
}

struct VerticalAttn : nn::Module {
  virtual Tensor forward(const Tensor& x, int64_t h, int64_t w, const Tensor& context) = 0;
};

// twins.LocallyGroupedAttnRPEContext: 7x7 windows over the H1 x W1 map of one latent token; q and
// k see cat(x, context_proj(context)) + the 192-dim sine embedding of the window-local position
// (0..6), v sees x only. Padding (zeros, right/bottom) before the projections.
struct LocalAttnContext : VerticalAttn {
  int64_t heads = 8, ws = 7, cdim;
  double scale;
  nn::Linear context_proj{nullptr}, q{nullptr}, k{nullptr}, v{nullptr}, proj{nullptr};
  LocalAttnContext(int64_t dim, int64_t vert_c_dim, int64_t encoder_latent_dim) : cdim(vert_c_dim) {
    scale = std::pow(static_cast<double>(dim / heads), -0.5);
    context_proj = register_module("context_proj", nn::Linear(encoder_latent_dim, vert_c_dim));
    q = register_module("q", nn::Linear(dim + vert_c_dim, dim));
    k = register_module("k", nn::Linear(dim + vert_c_dim, dim));
    v = register_module("v", nn::Linear(dim, dim));
    proj = register_module("proj", nn::Linear(dim, dim));
  }
  Tensor forward(const Tensor& x_in, int64_t h, int64_t w, const Tensor& context) override {
    const int64_t b = x_in.size(0), n = x_in.size(1), c = x_in.size(2), cqk = c + cdim;
    auto [x, xqk, pr, pb] = PadWithContext(x_in, context, context_proj, h, w, ws);
    const int64_t hp = x.size(1), wp = x.size(2), gh = hp / ws, gw = wp / ws;
    x = x.reshape({b, gh, ws, gw, ws, c}).transpose(2, 3);
    xqk = xqk.reshape({b, gh, ws, gw, ws, cqk}).transpose(2, 3);
    auto heads_of = [&](const Tensor& t) {
      return t.reshape({b, gh * gw, ws * ws, 1, heads, c / heads}).permute({3, 0, 1, 4, 2, 5})[0];
    };
    const Tensor vh = heads_of(Apply(v, x));
    const Tensor enc = LinearPosEmb(GridTokens(b, ws, ws, x.options()), cqk).view({b, ws, ws, cqk});
    xqk = xqk + enc.unsqueeze(1).unsqueeze(1);
    const Tensor qh = heads_of(Apply(q, xqk)), kh = heads_of(Apply(k, xqk));
    const Tensor attn = Attend(qh, kh, vh, scale, kNoLimit).transpose(2, 3).reshape({b, gh, gw, ws, ws, c});
    x = attn.transpose(2, 3).reshape({b, gh * ws, gw * ws, c});
    if (pr > 0 || pb > 0) x = x.slice(1, 0, h).slice(2, 0, w).contiguous();
    return Apply(proj, x.reshape({b, n, c}));
  }
};

// twins.GlobalSubSampleAttnRPEContext: the map is zero-padded to multiples of sr (4); q from
// cat(x, ctx) + 192-dim embedding of the padded grid; keys from sr_key (4x4/4 conv of cat(x, ctx)),
// values from sr_value (4x4/4 conv of x), both through the one shared LayerNorm; k gets the 128-dim
// embedding of 4 * subgrid.
struct GlobalAttnContext : VerticalAttn, WholeImageAttention {
  int64_t heads = 8, sr_ratio = 4, cdim;
  double scale;
  nn::Linear context_proj{nullptr}, q{nullptr}, k{nullptr}, v{nullptr}, proj{nullptr};
  Conv2d sr_key{nullptr}, sr_value{nullptr};
  nn::LayerNorm norm{nullptr};
  GlobalAttnContext(int64_t dim, int64_t vert_c_dim, int64_t encoder_latent_dim) : cdim(vert_c_dim) {
    scale = std::pow(static_cast<double>(dim / heads), -0.5);
    context_proj = register_module("context_proj", nn::Linear(encoder_latent_dim, vert_c_dim));
    q = register_module("q", nn::Linear(dim + vert_c_dim, dim));
    k = register_module("k", nn::Linear(dim, dim));
    v = register_module("v", nn::Linear(dim, dim));
    proj = register_module("proj", nn::Linear(dim, dim));
    sr_key = register_module("sr_key", Conv(dim + vert_c_dim, dim, sr_ratio, sr_ratio));
    sr_value = register_module("sr_value", Conv(dim, dim, sr_ratio, sr_ratio));
    norm = register_module("norm", LN(dim, 1e-5));
  }
  Tensor forward(const Tensor& x_in, int64_t h, int64_t w, const Tensor& context) override {
    const int64_t b = x_in.size(0), n = x_in.size(1), c = x_in.size(2), cqk = c + cdim;
    auto [x, xqk, pr, pb] = PadWithContext(x_in, context, context_proj, h, w, sr_ratio);
    const int64_t hp = x.size(1), wp = x.size(2), np = hp * wp;
    x = x.view({b, -1, c});
    xqk = xqk.view({b, -1, cqk});
    const Tensor enc_q = LinearPosEmb(GridTokens(b, hp, wp, x.options()), cqk);
    const Tensor qh = Apply(q, xqk + enc_q).reshape({b, np, heads, c / heads}).permute({0, 2, 1, 3});
    x = x.permute({0, 2, 1}).reshape({b, c, hp, wp});
    xqk = xqk.permute({0, 2, 1}).reshape({b, cqk, hp, wp});
    x = sr_value->forward(x).reshape({b, c, -1}).permute({0, 2, 1});
    xqk = sr_key->forward(xqk).reshape({b, c, -1}).permute({0, 2, 1});
    x = norm->forward(x);
    xqk = norm->forward(xqk);
    const int64_t hs = hp / sr_ratio, wsub = wp / sr_ratio;
    const Tensor enc_k = LinearPosEmb(GridTokens(b, hs, wsub, x.options()) * sr_ratio, c);
    const Tensor kh = Apply(k, xqk + enc_k).reshape({b, hs * wsub, heads, c / heads}).permute({0, 2, 1, 3});
    const Tensor vh = Apply(v, x).reshape({b, hs * wsub, heads, c / heads}).permute({0, 2, 1, 3});
    x = Attend(qh, kh, vh, scale, max_scores).transpose(1, 2).reshape({b, hp, wp, c});
    if (pr > 0 || pb > 0) x = x.slice(1, 0, h).slice(2, 0, w).contiguous();
    return Apply(proj, x.reshape({b, n, c}));
  }
};

// twins.Block with RPE + context: x + attn(LN(x)), x + Mlp(LN(x)); LayerNorm eps 1e-5 here.
struct VerticalBlock : nn::Module {
  nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  std::shared_ptr<VerticalAttn> attn;
  std::shared_ptr<Mlp> mlp;
  VerticalBlock(int64_t dim, bool local, int64_t vert_c_dim, int64_t encoder_latent_dim) {
    norm1 = register_module("norm1", LN(dim, 1e-5));
    if (local) {
      attn = register_module("attn", std::make_shared<LocalAttnContext>(dim, vert_c_dim, encoder_latent_dim));
    } else {
      attn = register_module("attn", std::make_shared<GlobalAttnContext>(dim, vert_c_dim, encoder_latent_dim));
    }
    norm2 = register_module("norm2", LN(dim, 1e-5));
    mlp = register_module("mlp", std::make_shared<Mlp>(dim, dim * 4));
  }
  Tensor forward(Tensor x, int64_t h, int64_t w, const Tensor& context) {
    x = x + attn->forward(norm1->forward(x), h, w, context);
    return x + mlp->forward(norm2->forward(x));
  }
};

struct VerticalSelfAttentionLayer : nn::Module {
  std::shared_ptr<VerticalBlock> local_block, global_block;
  VerticalSelfAttentionLayer(int64_t dim, int64_t vert_c_dim, int64_t encoder_latent_dim) {
    local_block = register_module("local_block", std::make_shared<VerticalBlock>(dim, true, vert_c_dim, encoder_latent_dim));
    global_block = register_module("global_block", std::make_shared<VerticalBlock>(dim, false, vert_c_dim, encoder_latent_dim));
  }
  Tensor forward(const Tensor& x, int64_t h, int64_t w, const Tensor& context) {
    return global_block->forward(local_block->forward(x, h, w, context), h, w, context);
  }
};

struct CostPerceiverEncoder : nn::Module {
  Tensor latent_tokens;
  std::shared_ptr<CostPatchEmbed> patch_embed;
  std::shared_ptr<LatentCrossAttention> input_layer;
  std::vector<std::shared_ptr<SelfAttentionLayer>> encoder_layers;
  std::vector<std::shared_ptr<VerticalSelfAttentionLayer>> vertical_layers;
  int64_t tokens;
  explicit CostPerceiverEncoder(const FlowFormerConfig& cfg) : tokens(cfg.cost_latent_token_num) {
    patch_embed = register_module("patch_embed", std::make_shared<CostPatchEmbed>(cfg.cost_latent_input_dim));
    latent_tokens = register_parameter("latent_tokens", torch::randn({1, cfg.cost_latent_token_num, cfg.cost_latent_dim}));
    const int64_t d = cfg.cost_latent_dim;
    input_layer = register_module("input_layer",
                                  std::make_shared<LatentCrossAttention>(d, d, d, cfg.cost_latent_input_dim * 2));
    auto el = register_module("encoder_layers", nn::ModuleList());
    auto vl = register_module("vertical_encoder_layers", nn::ModuleList());
    for (int i = 0; i < cfg.encoder_depth; ++i) {
      encoder_layers.push_back(std::make_shared<SelfAttentionLayer>(d));
      el->push_back(encoder_layers.back());
    }
    for (int i = 0; i < cfg.encoder_depth; ++i) {
      vertical_layers.push_back(std::make_shared<VerticalSelfAttentionLayer>(d, cfg.vert_c_dim, cfg.encoder_latent_dim));
      vl->push_back(vertical_layers.back());
    }
  }
};

// ------------------------------------------------------------------------------------------------
// Decoder (decoder.py, gru.py, gma.py)

// decoder.CrossAttentionLayer (flow_or_pe "and"): the 1-token query (flow token + 64-dim sine
// embedding of coords1) attends to the 8 cost-memory tokens; K and V are computed on the first
// iteration and reused.
struct DecoderCrossAttention : nn::Module {
  nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  nn::Linear q{nullptr}, k{nullptr}, v{nullptr}, proj{nullptr};
  Ffn ffn;
  int64_t dim;
  DecoderCrossAttention(int64_t qk_dim, int64_t v_dim, int64_t query_dim, int64_t tgt_dim) : dim(qk_dim) {
    norm1 = register_module("norm1", LN(query_dim, 1e-5));
    norm2 = register_module("norm2", LN(query_dim, 1e-5));
    q = register_module("q", nn::Linear(query_dim, qk_dim));
    k = register_module("k", nn::Linear(tgt_dim, qk_dim));
    v = register_module("v", nn::Linear(tgt_dim, v_dim));
    proj = register_module("proj", nn::Linear(v_dim, query_dim));
    ffn.Register(*this, query_dim);
  }
};

// gru.GMAUpdateBlock: BasicMotionEncoder (cor_planes 81 + 64), Aggregate (GMA global motion),
// SepConvGRU on cat(inp, motion, global motion) = 384 channels, flow head, 0.25 * mask head.
struct GmaUpdateBlock : nn::Module {
  Conv2d convc1{nullptr}, convc2{nullptr}, convf1{nullptr}, convf2{nullptr}, conv{nullptr};
  std::shared_ptr<SepConvGRU> gru;
  Conv2d head1{nullptr}, head2{nullptr};
  nn::Sequential mask{nullptr};
  Tensor gamma;
  Conv2d to_v{nullptr};
  GmaUpdateBlock(int64_t cor_planes, int64_t hidden) {
    auto enc = register_module("encoder", std::make_shared<nn::Module>());
    convc1 = enc->register_module("convc1", Conv(cor_planes, 256, 1));
    convc2 = enc->register_module("convc2", Conv(256, 192, 3, 1, 1));
    convf1 = enc->register_module("convf1", Conv(2, 128, 7, 1, 3));
    convf2 = enc->register_module("convf2", Conv(128, 64, 3, 1, 1));
    conv = enc->register_module("conv", Conv(64 + 192, 128 - 2, 3, 1, 1));
    gru = register_module("gru", std::make_shared<SepConvGRU>(hidden, 128 + hidden + hidden));
    auto fh = register_module("flow_head", std::make_shared<nn::Module>());
    head1 = fh->register_module("conv1", Conv(hidden, 256, 3, 1, 1));
    head2 = fh->register_module("conv2", Conv(256, 2, 3, 1, 1));
    mask = register_module("mask", nn::Sequential(Conv(128, 256, 3, 1, 1), nn::ReLU(), Conv(256, 64 * 9, 1)));
    auto agg = register_module("aggregator", std::make_shared<nn::Module>());
    gamma = agg->register_parameter("gamma", torch::zeros({1}));
    to_v = agg->register_module("to_v", Conv(128, 128, 1, 1, 0, /*bias=*/false));
  }
  // Returns (net, mask, delta_flow); the mask only with_mask (else undefined).
  std::tuple<Tensor, Tensor, Tensor> forward(const Tensor& net_in, const Tensor& inp, const Tensor& corr,
                                             const Tensor& flow, const Tensor& attention, bool with_mask) {
    Tensor cor = convc1->forward(corr).relu_();
    cor = convc2->forward(cor).relu_();
    Tensor flo = convf1->forward(flow).relu_();
    flo = convf2->forward(flo).relu_();
    const Tensor out = conv->forward(torch::cat({cor, flo}, 1)).relu_();
    const Tensor motion = torch::cat({out, flow}, 1);
    // gma.Aggregate (1 head of 128): motion + gamma * (attention @ to_v(motion)).
    const int64_t b = motion.size(0), c = motion.size(1), h = motion.size(2), w = motion.size(3);
    Tensor v = to_v->forward(motion).reshape({b, 1, c, h, w}).permute({0, 1, 3, 4, 2}).reshape({b, 1, h * w, c});
    Tensor agg = torch::einsum("bhij,bhjd->bhid", {attention, v});
    agg = agg.reshape({b, 1, h, w, c}).permute({0, 1, 4, 2, 3}).reshape({b, c, h, w});
    const Tensor motion_global = motion + gamma * agg;
    const Tensor net = gru->forward(net_in, torch::cat({inp, motion, motion_global}, 1));
    const Tensor delta = head2->forward(head1->forward(net).relu_());
    return {net, with_mask ? .25 * mask->forward(net) : Tensor(), delta};
  }
};

// gma.Attention(dim 128, heads 1, dim_head 128, max_pos_size 160): softmax over the 1/8 positions
// of (128^-0.5 q) . k. RelPosEmb (pos_emb) is built but unused (the position branch is commented
// out in the official forward).
struct GmaAttention : nn::Module, WholeImageAttention {
  Conv2d to_qk{nullptr};
  nn::Embedding rel_height{nullptr}, rel_width{nullptr};
  Tensor rel_ind;
  GmaAttention(int64_t dim, int64_t max_pos, int64_t dim_head) {
    to_qk = register_module("to_qk", Conv(dim, dim_head * 2, 1, 1, 0, /*bias=*/false));
    auto pe = register_module("pos_emb", std::make_shared<nn::Module>());
    rel_height = pe->register_module("rel_height", nn::Embedding(2 * max_pos - 1, dim_head));
    rel_width = pe->register_module("rel_width", nn::Embedding(2 * max_pos - 1, dim_head));
    const Tensor ar = torch::arange(max_pos, torch::kLong);
    rel_ind = pe->register_buffer("rel_ind", ar.view({1, -1}) - ar.view({-1, 1}) + (max_pos - 1));
  }
  Tensor forward(const Tensor& fmap) {
    const int64_t b = fmap.size(0), h = fmap.size(2), w = fmap.size(3);
    auto qk = to_qk->forward(fmap).chunk(2, 1);
    auto rearr = [&](const Tensor& t) { return t.reshape({b, 1, t.size(1), h, w}).permute({0, 1, 3, 4, 2}); };
    const Tensor q = std::pow(static_cast<double>(qk[0].size(1)), -0.5) * rearr(qk[0]);
    const Tensor k = rearr(qk[1]);
    if (b * (h * w) * (h * w) <= max_scores) {
      Tensor sim = torch::einsum("bhxyd,bhuvd->bhxyuv", {q, k});
      sim = sim.reshape({b, 1, h * w, h * w});
      return sim.softmax(-1);
    }
    // Large: the (HW)^2 attention is kept (every decoder iteration reuses it), but filled a chunk
    // of query rows at a time, without a second copy for the softmax.
    const int64_t n = h * w, d = q.size(-1), chunk = std::max<int64_t>(1, max_scores / (b * n));
    const Tensor qf = q.reshape({b, n, d}), kt = k.reshape({b, n, d}).transpose(1, 2);
    Tensor out = torch::empty({b, 1, n, n}, q.options());
    for (int64_t i = 0; i < n; i += chunk) {
      const int64_t m = std::min(chunk, n - i);
      out.narrow(2, i, m).copy_(torch::matmul(qf.narrow(1, i, m), kt).softmax(-1).unsqueeze(1));
    }
    return out;
  }
};

struct MemoryDecoder : nn::Module {
  Conv2d fte0{nullptr}, fte2{nullptr}, proj{nullptr};
  std::shared_ptr<DecoderCrossAttention> cross_attend;
  std::shared_ptr<GmaUpdateBlock> update_block;
  std::shared_ptr<GmaAttention> att;
  explicit MemoryDecoder(const FlowFormerConfig& cfg) {
    const int64_t dim = cfg.query_latent_dim;
    auto fte = register_module("flow_token_encoder", std::make_shared<nn::Module>());
    fte0 = fte->register_module("0", Conv(81, dim, 1));
    fte2 = fte->register_module("2", Conv(dim, dim, 1));
    // MAE pretraining head (gt_r > 0): conv 1x1 -> GELU -> conv 1x1 -> GELU -> conv 1x1; unused.
    auto ph = register_module("pretrain_head", std::make_shared<nn::Module>());
    ph->register_module("0", Conv(dim, dim * 2, 1));
    ph->register_module("2", Conv(dim * 2, dim * 2, 1));
    ph->register_module("4", Conv(dim * 2, cfg.gt_r * cfg.gt_r, 1));
    proj = register_module("proj", Conv(cfg.encoder_latent_dim, 256, 1));
    auto layer = register_module("decoder_layer", std::make_shared<nn::Module>());
    cross_attend = layer->register_module(
        "cross_attend", std::make_shared<DecoderCrossAttention>(dim, dim, dim, cfg.cost_latent_dim));
    update_block = register_module("update_block", std::make_shared<GmaUpdateBlock>(81 + dim, 128));
    att = register_module("att", std::make_shared<GmaAttention>(128, 160, 128));
  }
};

struct MemoryEncoder : nn::Module {
  std::shared_ptr<TwinsEncoder> feat_encoder;
  std::shared_ptr<CostPerceiverEncoder> cost_perceiver_encoder;
  explicit MemoryEncoder(const FlowFormerConfig& cfg) {
    feat_encoder = register_module("feat_encoder", std::make_shared<TwinsEncoder>());
    cost_perceiver_encoder = register_module("cost_perceiver_encoder", std::make_shared<CostPerceiverEncoder>(cfg));
  }
};

// utils.bilinear_sampler: grid_sample(align_corners=True, zeros) at pixel coords (..., 2) = (x, y),
// normalised as 2 * x / (W - 1) - 1.
Tensor BilinearSampler(const Tensor& img, const Tensor& coords) {
  const int64_t h = img.size(-2), w = img.size(-1);
  auto xy = coords.split_with_sizes({1, 1}, -1);
  const Tensor xg = 2 * xy[0] / (w - 1) - 1;
  const Tensor yg = 2 * xy[1] / (h - 1) - 1;
  return F::grid_sample(img, torch::cat({xg, yg}, -1),
                        F::GridSampleFuncOptions().mode(torch::kBilinear).padding_mode(torch::kZeros).align_corners(true));
}

}  // namespace

struct FlowFormer::Parts {
  std::shared_ptr<MemoryEncoder> memory_encoder;
  std::shared_ptr<MemoryDecoder> memory_decoder;
  std::shared_ptr<TwinsEncoder> context_encoder;
};

FlowFormer::FlowFormer(const FlowFormerConfig& config) : config_(config), parts_(std::make_unique<Parts>()) {
  if (config_.decoder_depth <= 0 || config_.cost_latent_token_num <= 0 || config_.encoder_depth < 0 ||
      config_.cost_latent_dim % 8 != 0 || config_.query_latent_dim % 8 != 0 || config_.encoder_latent_dim != 256 ||
      config_.cost_latent_input_dim != 64 || config_.vert_c_dim <= 0 || config_.gt_r <= 0) {
    throw std::invalid_argument("FlowFormerConfig: unsupported sizes (encoder_latent_dim must be 256 (the "
                                "backbone), cost_latent_input_dim 64, latent widths divisible by 8)");
  }
  parts_->memory_encoder = register_module("memory_encoder", std::make_shared<MemoryEncoder>(config_));
  parts_->memory_decoder = register_module("memory_decoder", std::make_shared<MemoryDecoder>(config_));
  parts_->context_encoder = register_module("context_encoder", std::make_shared<TwinsEncoder>());
  if (config_.max_attention_scores < 1) throw std::invalid_argument("FlowFormerConfig: max_attention_scores must be >= 1");
  for (const auto& m : modules(/*include_self=*/false))
    if (auto* a = dynamic_cast<WholeImageAttention*>(m.get())) a->max_scores = config_.max_attention_scores;
}

FlowFormer::~FlowFormer() = default;

void FlowFormer::ValidateInputSize(int64_t height, int64_t width) const {
  if (height < 32 || width < 32) {
    throw std::invalid_argument(
        Name() + ": input of " + std::to_string(height) + "x" + std::to_string(width) +
        " (HxW, after padding to a multiple of 8) is too small: both sides must be at least 32 px "
        "(the twins backbone samples the 1/4 map with an 8x8 stride-8 convolution).");
  }
}

FlowOutput FlowFormer::Forward(const Tensor& image1_in, const Tensor& image2_in, const ForwardOptions& options) {
  if (image1_in.dim() != 4 || image1_in.size(1) != 3 || image1_in.sizes() != image2_in.sizes()) {
    throw std::invalid_argument(Name() + ": images must both be (N, 3, H, W)");
  }
  const int64_t n = image1_in.size(0), ht = image1_in.size(2), wd = image1_in.size(3);
  if (ht % 8 != 0 || wd % 8 != 0) {
    throw std::invalid_argument(Name() + ": H and W must be multiples of 8 (got " + std::to_string(ht) + "x" +
                                std::to_string(wd) + "); pad with InputPadder or use Estimate()");
  }
  ValidateInputSize(ht, wd);
  const int iters = options.iters > 0 ? options.iters : config_.decoder_depth;
  ForwardTrace* trace = options.trace;
  auto& p = *parts_;
  auto& cpe = *p.memory_encoder->cost_perceiver_encoder;
  auto& dec = *p.memory_decoder;

  const Tensor image1 = NormalizeImage(image1_in);
  const Tensor image2 = NormalizeImage(image2_in);

  const Tensor context_raw = p.context_encoder->forward(image1);
  const Tensor feat_s = p.memory_encoder->feat_encoder->forward(image1);
  const Tensor feat_t = p.memory_encoder->feat_encoder->forward(image2);
  if (trace) {
    trace->cnet_out = context_raw;
    trace->fnet_fmap1 = feat_s;
    trace->named["context_encoder_out"] = context_raw;
    trace->named["feat_encoder_img1"] = feat_s;
    trace->named["feat_encoder_img2"] = feat_t;
  }

  // MemoryEncoder.corr: einsum('bhid, bhjd -> bhij') of the two 1/8 maps, one head, NOT scaled.
  const int64_t c = feat_s.size(1), h1 = feat_s.size(2), w1 = feat_s.size(3);
  auto tokens = [&](const Tensor& f) {  // 'b (heads d) h w -> b heads (h w) d'
    return f.reshape({n, 1, c, h1, w1}).permute({0, 1, 3, 4, 2}).reshape({n, 1, h1 * w1, c});
  };
  const bool on_demand = options.corr == CorrImpl::kOnDemand;
  const int64_t chunk = std::max(1, config_.on_demand_chunk);
  Tensor cost_maps, patches, x;
  int64_t h3 = 0, w3 = 0;
  if (!on_demand) {
    const Tensor corr = torch::einsum("bhid,bhjd->bhij", {tokens(feat_s), tokens(feat_t)}).view({n, 1, h1, w1, h1, w1});
    cost_maps = corr.permute({0, 2, 3, 1, 4, 5}).contiguous().view({n * h1 * w1, 1, h1, w1});
    // CostPerceiverEncoder.forward
    patches = cpe.patch_embed->forward(cost_maps, h3, w3);
    x = cpe.input_layer->forward(cpe.latent_tokens, patches);
  } else {  // the same per source pixel, a chunk of source pixels at a time
    const Tensor src = tokens(feat_s).reshape({n * h1 * w1, c}), tgt = tokens(feat_t).reshape({n, h1 * w1, c});
    std::vector<Tensor> parts;
    for (int64_t b = 0; b < n; ++b)
      for (int64_t i = 0; i < h1 * w1; i += chunk) {
        const int64_t m = std::min(chunk, h1 * w1 - i);
        const Tensor maps = torch::matmul(src.narrow(0, b * h1 * w1 + i, m), tgt[b].t()).view({m, 1, h1, w1});
        parts.push_back(cpe.input_layer->forward(cpe.latent_tokens, cpe.patch_embed->forward(maps, h3, w3)));
      }
    x = torch::cat(parts, 0);
  }
  const Tensor short_cut = x;
  const int64_t t = cpe.tokens;
  for (size_t i = 0; i < cpe.encoder_layers.size(); ++i) {
    x = cpe.encoder_layers[i]->forward(x);
    x = x.view({n, h1 * w1, t, -1}).permute({0, 2, 1, 3}).reshape({n * t, h1 * w1, -1});
    x = cpe.vertical_layers[i]->forward(x, h1, w1, context_raw);
    x = x.view({n, t, h1 * w1, -1}).permute({0, 2, 1, 3}).reshape({n * h1 * w1, t, -1});
  }
  const Tensor cost_memory = x + short_cut;  // cost_encoder_res
  if (trace) {
    if (cost_maps.defined()) trace->named["cost_maps"] = cost_maps;
    if (patches.defined()) trace->named["patch_embed_tokens"] = patches;
    trace->named["cost_memory"] = cost_memory;
  }

  // MemoryDecoder.forward
  const Tensor coords0 = CoordsGrid(n, h1, w1, context_raw.options());
  Tensor coords1 = CoordsGrid(n, h1, w1, context_raw.options());
  if (options.flow_init.defined()) coords1 = coords1 + options.flow_init;
  const Tensor context = dec.proj->forward(context_raw);
  auto split = torch::split_with_sizes(context, {128, 128}, 1);
  Tensor net = torch::tanh(split[0]);
  const Tensor inp = torch::relu(split[1]);
  const Tensor attention = dec.att->forward(inp);
  if (trace) {
    trace->named["decoder_context_proj"] = context;
    trace->named["gma_attention"] = attention;
  }

  // 9x9 offsets: delta[i][j] = (dy_i, dx_j) stacked from meshgrid(dy, dx) and ADDED to (x, y), so
  // the first offset moves x: the lookup channel is (x offset + 4) * 9 + (y offset + 4).
  const int64_t r = 4;
  const Tensor lin = torch::linspace(-r, r, 2 * r + 1, context.options());
  const auto mesh = torch::meshgrid({lin, lin}, "ij");
  const Tensor delta = torch::stack({mesh[0], mesh[1]}, -1).view({1, 2 * r + 1, 2 * r + 1, 2});

  auto& ca = *dec.cross_attend;
  Tensor key, value;
  FlowOutput out;
  const int64_t qdim = ca.dim;
  for (int itr = 0; itr < iters; ++itr) {
    coords1 = coords1.detach();
    // encode_flow_token
    const Tensor centroid = coords1.permute({0, 2, 3, 1}).reshape({n * h1 * w1, 1, 1, 2});
    Tensor cost_forward;
    if (!on_demand) {
      cost_forward = BilinearSampler(cost_maps, centroid + delta).view({n, h1, w1, -1}).permute({0, 3, 1, 2});
    } else {  // sample fmap2 at the 81 points of each source pixel, then the dot product with fmap1
      const Tensor points = (centroid + delta).view({n, h1 * w1, -1, 2});
      const Tensor src = tokens(feat_s).reshape({n, h1 * w1, c});
      std::vector<Tensor> rows;
      for (int64_t b = 0; b < n; ++b) {
        std::vector<Tensor> part;
        for (int64_t i = 0; i < h1 * w1; i += chunk) {
          const int64_t m = std::min(chunk, h1 * w1 - i);
          const Tensor sampled = BilinearSampler(feat_t.narrow(0, b, 1), points[b].narrow(0, i, m).unsqueeze(0));  // (1, C, m, 81)
          part.push_back(torch::einsum("cmk,mc->mk", {sampled[0], src[b].narrow(0, i, m)}));
        }
        rows.push_back(torch::cat(part, 0));
      }
      cost_forward = torch::stack(rows, 0).view({n, h1, w1, -1}).permute({0, 3, 1, 2});
    }
    Tensor query = dec.fte2->forward(torch::gelu(dec.fte0->forward(cost_forward)));
    query = query.permute({0, 2, 3, 1}).contiguous().view({n * h1 * w1, 1, qdim});

    // MemoryDecoderLayer / CrossAttentionLayer
    if (!key.defined()) {
      key = Apply(ca.k, cost_memory);
      value = Apply(ca.v, cost_memory);
    }
    const Tensor qc = coords1.contiguous().view({n, 2, -1}).permute({0, 2, 1}).unsqueeze(2).contiguous().view(
        {n * h1 * w1, 1, 2});
    const Tensor qc_enc = LinearPosEmb(qc, ca.dim);
    const Tensor qn = ca.norm1->forward(query);
    Tensor xg = MultiHeadAttention(Apply(ca.q, qn + qc_enc), key, value, 8);
    xg = Apply(ca.proj, xg);
    xg = query + xg;
    xg = xg + ca.ffn(ca.norm2->forward(xg));
    const Tensor cost_global = xg.view({n, h1, w1, qdim}).permute({0, 3, 1, 2});

    const Tensor corr_feat = torch::cat({cost_global, cost_forward}, 1);
    const Tensor flow = coords1 - coords0;
    const bool keep = !options.final_only || itr + 1 == iters;
    auto [net_new, up_mask, delta_flow] = dec.update_block->forward(net, inp, corr_feat, flow, attention, keep);
    net = net_new;
    coords1 = coords1 + delta_flow;
    const Tensor flow_low = coords1 - coords0;
    if (keep) out.flow_predictions.push_back(ConvexUpsample(8 * flow_low, ConvexWeights(up_mask)));
    if (trace) {
      trace->cost_global.push_back(cost_global);
      trace->corr.push_back(corr_feat);
      trace->delta_flow.push_back(delta_flow);
      trace->flow_low.push_back(flow_low);
    }
  }
  out.flow = out.flow_predictions.back();
  out.flow_low = coords1 - coords0;
  return out;
}

}  // namespace fa::nets
