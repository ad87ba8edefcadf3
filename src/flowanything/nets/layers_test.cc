#include "flowanything/nets/layers.h"

#include "flowanything/nets/numerics.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace fa::nets {
namespace {

double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  return (a.to(torch::kFloat64) - b.to(torch::kFloat64)).abs().max().item<double>();
}

// LibTorch's convolution of the module's current weights (the exact result).
torch::Tensor Exact(Conv2d& conv, const torch::Tensor& x) {
  torch::NoGradGuard no_grad;
  const auto& o = conv->options;
  const auto& pad = c10::get<torch::ExpandingArray<2>>(o.padding());
  return torch::conv2d(x, conv->weight, conv->bias, *o.stride(), *pad, *o.dilation(), o.groups());
}

torch::Tensor WinogradForward(Conv2d& conv, const torch::Tensor& x) {
  torch::NoGradGuard no_grad;
  const FastNumericsScope scope(true);
  return conv(x);
}

TEST(Conv2d, WinogradAgreesWithLibTorchWithinRounding) {
  if (!WinogradAvailable()) GTEST_SKIP() << "no oneDNN Winograd convolution in this build or on this CPU";
  torch::manual_seed(3);
  struct Case {
    int64_t n, c, k, h, w, pad;
    bool bias;
  };
  // Odd sizes (partial 4x4 tiles), a batch, no bias, few output channels (RAFT's flow head), no padding.
  for (const Case& t : {Case{1, 64, 96, 37, 45, 1, true}, Case{2, 128, 128, 23, 31, 1, false},
                        Case{1, 256, 2, 16, 20, 1, true}, Case{1, 32, 48, 19, 17, 0, true}}) {
    Conv2d conv(torch::nn::Conv2dOptions(t.c, t.k, 3).padding(t.pad).bias(t.bias));
    const torch::Tensor x = torch::randn({t.n, t.c, t.h, t.w});
    const torch::Tensor exact = Exact(conv, x);
    const int64_t before = WinogradForwardCount();
    const torch::Tensor fast = WinogradForward(conv, x);
    EXPECT_EQ(WinogradForwardCount(), before + 1) << "c " << t.c << " k " << t.k;
    ASSERT_EQ(fast.sizes(), exact.sizes());
    const double scale = exact.abs().max().item<double>();
    // Float rounding of a different algorithm: far below the output, far above nothing.
    EXPECT_LE(MaxAbsDiff(fast, exact), 1e-5 * scale) << "c " << t.c << " k " << t.k;
    EXPECT_GT(MaxAbsDiff(fast, exact), 0.0) << "the Winograd result is LibTorch's bit for bit: not the Winograd path?";
  }
}

TEST(Conv2d, WinogradSeesWeightsChangedInPlace) {
  if (!WinogradAvailable()) GTEST_SKIP() << "no oneDNN Winograd convolution in this build or on this CPU";
  torch::manual_seed(4);
  Conv2d conv(torch::nn::Conv2dOptions(64, 64, 3).padding(1));
  const torch::Tensor x = torch::randn({1, 64, 24, 24});
  WinogradForward(conv, x);  // caches the transformed weights
  {
    torch::NoGradGuard no_grad;
    conv->weight.mul_(-2).add_(0.01);  // what an optimizer step does
    conv->bias.add_(1);
  }
  const torch::Tensor exact = Exact(conv, x);
  EXPECT_LE(MaxAbsDiff(WinogradForward(conv, x), exact), 1e-5 * exact.abs().max().item<double>());
  // A new weight tensor (load_state_dict-like assignment of the data) as well.
  {
    torch::NoGradGuard no_grad;
    conv->weight.set_data(torch::randn_like(conv->weight));
  }
  const torch::Tensor exact2 = Exact(conv, x);
  EXPECT_LE(MaxAbsDiff(WinogradForward(conv, x), exact2), 1e-5 * exact2.abs().max().item<double>());
  // Twice in a row without a forward between (the freed storage's address must not look unchanged),
  // and one with another output width (its own primitive).
  {
    torch::NoGradGuard no_grad;
    conv->weight.set_data(torch::randn_like(conv->weight));
    conv->weight.set_data(torch::randn_like(conv->weight));
  }
  const int64_t before = WinogradForwardCount();
  const torch::Tensor exact3 = Exact(conv, x);
  EXPECT_LE(MaxAbsDiff(WinogradForward(conv, x), exact3), 1e-5 * exact3.abs().max().item<double>());
  {
    torch::NoGradGuard no_grad;
    conv->weight.set_data(torch::randn({32, 64, 3, 3}));
    conv->bias.set_data(torch::randn({32}));
  }
  const torch::Tensor exact4 = Exact(conv, x);
  const torch::Tensor fast4 = WinogradForward(conv, x);
  ASSERT_EQ(fast4.sizes(), exact4.sizes());
  EXPECT_LE(MaxAbsDiff(fast4, exact4), 1e-5 * exact4.abs().max().item<double>());
  EXPECT_EQ(WinogradForwardCount(), before + 2) << "not the Winograd path";
  // More input shapes than the cache keeps: each still right.
  for (int64_t side : {12, 13, 14, 15, 16, 17, 12}) {
    const torch::Tensor xs = torch::randn({1, 64, side, side + 1});
    const torch::Tensor e = Exact(conv, xs);
    EXPECT_LE(MaxAbsDiff(WinogradForward(conv, xs), e), 1e-5 * e.abs().max().item<double>()) << side;
  }
}

TEST(Conv2d, LibTorchPathWhereWinogradMayNotRun) {
  torch::manual_seed(5);
  const torch::Tensor x = torch::randn({1, 32, 20, 20});
  const int64_t before = WinogradForwardCount();
  Conv2d plain(torch::nn::Conv2dOptions(32, 32, 3).padding(1));
  Conv2d strided(torch::nn::Conv2dOptions(32, 32, 3).padding(1).stride(2));
  Conv2d wide(torch::nn::Conv2dOptions(32, 32, {1, 7}).padding({0, 3}));  // 1x5 and 5x1 only: Winograd1d
  Conv2d grouped(torch::nn::Conv2dOptions(32, 32, 3).padding(1).groups(4));
  {
    const FastNumericsScope scope(true);
    // Autograd on: training must see LibTorch's convolution and its gradients, bit for bit.
    const torch::Tensor y = plain(x);
    EXPECT_TRUE(y.requires_grad());
    EXPECT_EQ(MaxAbsDiff(y.detach(), Exact(plain, x)), 0.0);
    torch::NoGradGuard no_grad;
    for (Conv2d* c : {&strided, &wide, &grouped}) EXPECT_EQ(MaxAbsDiff((*c)(x), Exact(*c, x)), 0.0);
    Conv2d narrow(torch::nn::Conv2dOptions(8, 8, 3).padding(1));  // fewer than 16 input channels
    const torch::Tensor x8 = torch::randn({1, 8, 20, 24});
    EXPECT_EQ(MaxAbsDiff(narrow(x8), Exact(narrow, x8)), 0.0);
    Conv2d doubles(torch::nn::Conv2dOptions(32, 32, 3).padding(1));
    doubles->to(torch::kFloat64);
    const torch::Tensor x64 = x.to(torch::kFloat64);
    EXPECT_EQ(MaxAbsDiff(doubles(x64), Exact(doubles, x64)), 0.0) << "float64 goes to LibTorch";
  }
  {
    torch::NoGradGuard no_grad;  // no scope open: LibTorch's
    EXPECT_EQ(MaxAbsDiff(plain(x), Exact(plain, x)), 0.0);
    const FastNumericsScope off(false);
    EXPECT_EQ(MaxAbsDiff(plain(x), Exact(plain, x)), 0.0);
  }
  EXPECT_EQ(WinogradForwardCount(), before);
}

// The oneDNN products (Matmul, Linear, 1x1 Conv2d) against LibTorch's, and LibTorch's bit for bit
// without fast numerics or with autograd on.
TEST(Layers, OnednnProductsAgreeWithLibTorchWithinRounding) {
  torch::manual_seed(7);
  // The correlation volume's shape: a transposed view times a plain batch.
  const torch::Tensor f1 = torch::randn({2, 1, 64, 300}), f2 = torch::randn({2, 1, 64, 280});
  const torch::Tensor x = torch::randn({1, 17, 23, 96});  // channels last, as ConvNeXt's Linear sees it
  const torch::Tensor img = torch::randn({2, 48, 19, 21});
  Linear linear(96, 200);
  Conv2d pointwise(torch::nn::Conv2dOptions(48, 80, 1));
  torch::NoGradGuard no_grad;
  const torch::Tensor vol_exact = torch::matmul(f1.transpose(-2, -1), f2);
  const torch::Tensor lin_exact = torch::nn::functional::linear(x, linear->weight, linear->bias);
  const torch::Tensor pw_exact = Exact(pointwise, img);
  {  // no scope: LibTorch's (whose OpenBLAS products may differ from call to call in the last bit)
    const int64_t before = OnednnMatmulCount();
    Matmul(f1.transpose(-2, -1), f2);
    linear(x);
    EXPECT_EQ(MaxAbsDiff(pointwise(img), pw_exact), 0.0);
    EXPECT_EQ(OnednnMatmulCount(), before);
  }
  const FastNumericsScope fast(true);
  const int64_t before = OnednnMatmulCount();
  const torch::Tensor vol = Matmul(f1.transpose(-2, -1), f2);
  const torch::Tensor lin = linear(x);
  const torch::Tensor pw = pointwise(img);
  ASSERT_EQ(vol.sizes(), vol_exact.sizes());
  ASSERT_EQ(lin.sizes(), lin_exact.sizes());
  ASSERT_EQ(pw.sizes(), pw_exact.sizes());
  EXPECT_LE(MaxAbsDiff(vol, vol_exact), 1e-5 * vol_exact.abs().max().item<double>());
  EXPECT_LE(MaxAbsDiff(lin, lin_exact), 1e-5 * lin_exact.abs().max().item<double>());
  EXPECT_LE(MaxAbsDiff(pw, pw_exact), 1e-5 * pw_exact.abs().max().item<double>());
  if (OnednnAvailable()) {
    EXPECT_EQ(OnednnMatmulCount(), before + 3) << "the products did not run on oneDNN";
  } else {
    EXPECT_EQ(OnednnMatmulCount(), before);
  }
  // Empty, a 2-D right-hand side broadcast over the batch, and mismatched shapes left to torch::matmul.
  EXPECT_EQ(Matmul(torch::randn({2, 0, 8}), torch::randn({2, 8, 3})).sizes(), (std::vector<int64_t>{2, 0, 3}));
  EXPECT_EQ(Matmul(torch::randn({4, 0}), torch::randn({0, 3})).abs().sum().item<double>(), 0.0);
  const torch::Tensor w2 = torch::randn({300, 40});
  const torch::Tensor a3 = torch::randn({3, 5, 300});
  EXPECT_LE(MaxAbsDiff(Matmul(a3, w2), torch::matmul(a3, w2)), 1e-5 * torch::matmul(a3, w2).abs().max().item<double>());
  EXPECT_THROW(Matmul(a3, torch::randn({299, 4})), c10::Error);
  const torch::Tensor strided = torch::randn({3, 5, 600}).slice(2, 0, 600, 2);  // inner stride 2
  EXPECT_LE(MaxAbsDiff(Matmul(strided, w2), torch::matmul(strided, w2)),
            1e-5 * torch::matmul(strided, w2).abs().max().item<double>());
  {
    torch::AutoGradMode grad(true);  // autograd on: LibTorch's, with a graph
    const int64_t products = OnednnMatmulCount();
    const torch::Tensor y = linear(x);
    EXPECT_TRUE(y.requires_grad());
    EXPECT_EQ(OnednnMatmulCount(), products);
  }
}

TEST(Conv2d, ScopesNestAndRestore) {
  if (!WinogradAvailable()) GTEST_SKIP() << "no oneDNN Winograd convolution in this build or on this CPU";
  torch::manual_seed(6);
  Conv2d conv(torch::nn::Conv2dOptions(32, 32, 3).padding(1));
  const torch::Tensor x = torch::randn({1, 32, 16, 16});
  torch::NoGradGuard no_grad;
  const FastNumericsScope on(true);
  int64_t count = WinogradForwardCount();
  {
    const FastNumericsScope off(false);
    conv(x);
    EXPECT_EQ(WinogradForwardCount(), count);
  }
  conv(x);
  EXPECT_EQ(WinogradForwardCount(), count + 1);
}


// The 1x5 and 5x1 convolutions of the separable ConvGRU under fast numerics: the F(4, 5) Winograd
// path (winograd_1d.h), within float rounding of LibTorch's, on sizes that leave partial tiles, with
// and without bias, batched; and the weights it caches are remade when they change in place.
TEST(Conv2d, Winograd1dAgreesWithLibTorchWithinRounding) {
  if (!OnednnAvailable()) GTEST_SKIP() << "no oneDNN in this build (the 1-D Winograd path needs its product)";
  torch::manual_seed(4);
  for (const bool across : {true, false}) {
    for (const auto& [n, h, w, bias] : {std::make_tuple(1, 46, 62, true), std::make_tuple(2, 13, 17, false),
                                        std::make_tuple(1, 3, 2, true)}) {
      const std::vector<int64_t> kernel = across ? std::vector<int64_t>{1, 5} : std::vector<int64_t>{5, 1};
      const std::vector<int64_t> pad = across ? std::vector<int64_t>{0, 2} : std::vector<int64_t>{2, 0};
      Conv2d conv(torch::nn::Conv2dOptions(96, 40, kernel).padding(pad).bias(bias));
      const torch::Tensor x = torch::randn({n, 96, h, w});
      const int64_t before = WinogradForwardCount();
      const torch::Tensor fast = WinogradForward(conv, x), exact = Exact(conv, x);
      EXPECT_EQ(WinogradForwardCount(), before + 1);
      ASSERT_EQ(fast.sizes(), exact.sizes());
      const double scale = exact.abs().max().item<double>();
      // Float rounding of a different algorithm, as the 3x3 Winograd's: far below the output, not 0.
      EXPECT_LE(MaxAbsDiff(fast, exact), 1e-5 * scale) << (across ? "1x5 " : "5x1 ") << h << "x" << w;
      EXPECT_GT(MaxAbsDiff(fast, exact), 0.0);
      {
        torch::NoGradGuard no_grad;
        conv->weight.mul_(-0.5);  // in place: the cached transform must follow
      }
      EXPECT_LE(MaxAbsDiff(WinogradForward(conv, x), Exact(conv, x)), 1e-5 * scale);
    }
  }
}

// The gates' pair: under fast numerics one convolution of the stacked weights (one Winograd
// forward for both), each output within float rounding of its own exact convolution, and the
// stacked weights follow either weight changed in place; without fast numerics, with autograd on,
// or for convolutions of different geometry, each its own forward, bit for bit.
TEST(ConvPair, OneStackedConvolutionUnderFastNumericsElseEachItsOwn) {
  torch::manual_seed(8);
  Conv2d a(torch::nn::Conv2dOptions(48, 24, 3).padding(1)), b(torch::nn::Conv2dOptions(48, 40, 3).padding(1));
  const torch::Tensor x = torch::randn({1, 48, 23, 31});
  ConvPair pair;
  {
    torch::NoGradGuard no_grad;
    const FastNumericsScope fast(true);
    for (int round = 0; round < 2; ++round) {
      const int64_t before = WinogradForwardCount();
      const auto [ya, yb] = pair(*a, *b, x);
      if (WinogradAvailable()) {
        EXPECT_EQ(WinogradForwardCount(), before + 1) << "one convolution for both";
      }
      const torch::Tensor ea = Exact(a, x), eb = Exact(b, x);
      ASSERT_EQ(ya.sizes(), ea.sizes());
      ASSERT_EQ(yb.sizes(), eb.sizes());
      EXPECT_LE(MaxAbsDiff(ya, ea), 1e-5 * ea.abs().max().item<double>()) << "round " << round;
      EXPECT_LE(MaxAbsDiff(yb, eb), 1e-5 * eb.abs().max().item<double>()) << "round " << round;
      b->weight.mul_(-0.5);  // in place: the next round must see it
      a->bias.add_(1.0);
    }
  }
  const auto exact_pair = [&](const torch::Tensor& in) {
    const auto [ya, yb] = pair(*a, *b, in);
    EXPECT_TRUE(torch::equal(ya, a(in)) && torch::equal(yb, b(in)));
  };
  {
    torch::NoGradGuard no_grad;
    exact_pair(x);  // no fast numerics
  }
  {
    const FastNumericsScope fast(true);
    const auto [ya, yb] = pair(*a, *b, x);  // autograd on: training
    EXPECT_TRUE(ya.requires_grad() && yb.requires_grad());
    EXPECT_TRUE(torch::equal(ya.detach(), Exact(a, x)) && torch::equal(yb.detach(), Exact(b, x)));
    torch::NoGradGuard no_grad;
    Conv2d other(torch::nn::Conv2dOptions(48, 24, 3).padding(2).dilation(2));
    const auto [oa, ob] = pair(*a, *other, x);
    EXPECT_LE(MaxAbsDiff(oa, Exact(a, x)), 1e-5 * oa.abs().max().item<double>());
    EXPECT_TRUE(torch::equal(ob, Exact(other, x))) << "different geometry: each its own (LibTorch's here)";
  }
}

// A convolution and its eval-mode BatchNorm: under fast numerics one convolution of the folded
// weights, within float rounding of bn(conv(x)), for a Winograd geometry and a strided one
// (LibTorch's kernel, folded weights), following the statistics changed in place; with the norm
// in training mode or without fast numerics, bn(conv(x)) bit for bit.
TEST(ConvBatchNorm, FoldedUnderFastNumericsElseConvThenNorm) {
  torch::manual_seed(9);
  Conv2d plain(torch::nn::Conv2dOptions(32, 48, 3).padding(1));
  Conv2d strided(torch::nn::Conv2dOptions(32, 48, 3).padding(1).stride(2).bias(false));
  torch::nn::BatchNorm2d bn(48);
  {
    torch::NoGradGuard no_grad;
    bn->weight.uniform_(0.5, 2.0);
    bn->bias.uniform_(-1.0, 1.0);
    bn->running_mean.uniform_(-0.5, 0.5);
    bn->running_var.uniform_(0.2, 3.0);
  }
  bn->eval();
  const torch::Tensor x = torch::randn({2, 32, 20, 26});
  const auto reference = [&](Conv2d& c) {
    torch::NoGradGuard no_grad;
    return bn->forward(torch::conv2d(x, c->weight, c->bias, *c->options.stride(),
                                     c10::get<torch::ExpandingArray<2>>(c->options.padding())));
  };
  ConvBatchNorm fold_plain, fold_strided;
  {
    torch::NoGradGuard no_grad;
    const FastNumericsScope fast(true);
    for (int round = 0; round < 2; ++round) {
      for (auto [conv, fold] : {std::make_pair(&plain, &fold_plain), std::make_pair(&strided, &fold_strided)}) {
        const torch::Tensor want = reference(*conv), got = (*fold)(**conv, *bn, x);
        ASSERT_EQ(got.sizes(), want.sizes());
        EXPECT_LE(MaxAbsDiff(got, want), 1e-5 * want.abs().max().item<double>()) << "round " << round;
        EXPECT_GT(MaxAbsDiff(got, want), 0.0) << "the folded weights round differently";
      }
      bn->running_var.mul_(1.5);  // in place: the next round must see it
      bn->running_mean.add_(0.25);
    }
    const FastNumericsScope exact(false);
    EXPECT_TRUE(torch::equal(fold_plain(*plain, *bn, x), bn->forward(plain->forward(x))));
  }
  bn->train();  // batch statistics, and the running ones updated: never folded
  torch::NoGradGuard no_grad;
  const FastNumericsScope fast(true);
  const torch::Tensor mean_before = bn->running_mean.clone();
  torch::nn::BatchNorm2d twin(48);
  twin->weight.copy_(bn->weight);
  twin->bias.copy_(bn->bias);
  twin->running_mean.copy_(bn->running_mean);
  twin->running_var.copy_(bn->running_var);
  const torch::Tensor got = fold_strided(*strided, *bn, x);
  EXPECT_TRUE(torch::equal(got, twin->forward(strided->forward(x))));
  EXPECT_FALSE(torch::equal(bn->running_mean, mean_before)) << "training mode updates the running mean";
}

// RAFT's instance norm (no affine parameters, no running statistics): under fast numerics our own
// pass, within float rounding of LibTorch's, on planes of a non-multiple of 16 values, one with a
// large offset (the variance is taken about the mean) and a constant one; otherwise, with autograd
// on or with affine parameters, LibTorch's, bit for bit.
TEST(InstanceNorm, OwnPassUnderFastNumericsElseLibTorchs) {
  torch::manual_seed(10);
  torch::nn::InstanceNorm2d norm(24), affine(torch::nn::InstanceNorm2dOptions(24).affine(true));
  torch::Tensor x = torch::randn({2, 24, 19, 23}) * 3;
  x[0][1] += 1000.0f;
  x[1][2].fill_(5.0f);
  torch::NoGradGuard no_grad;
  const torch::Tensor want = norm->forward(x);
  {
    const FastNumericsScope fast(true);
    const torch::Tensor got = InstanceNorm(*norm, x);
    ASSERT_EQ(got.sizes(), want.sizes());
    EXPECT_LE(MaxAbsDiff(got, want), 1e-4) << "normalised values are O(1)";
    EXPECT_GT(MaxAbsDiff(got, want), 0.0) << "our own pass rounds differently";
    EXPECT_EQ(got[1][2].abs().max().item<float>(), 0.0f) << "a constant plane is 0 (LibTorch's: within 1e-4)";
    EXPECT_TRUE(torch::equal(InstanceNorm(*affine, x), affine->forward(x)));
  }
  EXPECT_TRUE(torch::equal(InstanceNorm(*norm, x), want)) << "no fast numerics";
}

}  // namespace
}  // namespace fa::nets
