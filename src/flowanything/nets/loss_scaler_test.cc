// The fp16 loss scaler (nets/training.h LossScaler) against torch.cuda.amp.GradScaler's rules:
// gradients divided exactly by the scale, an inf or NaN anywhere reported, backoff on overflow,
// growth after growth_interval finite steps, and a state that round-trips.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <limits>

#include "flowanything/nets/training.h"

namespace fa::nets {
namespace {

std::vector<torch::Tensor> ParamsWithGrads(const std::vector<std::vector<float>>& grads) {
  std::vector<torch::Tensor> params;
  for (const auto& g : grads) {
    torch::Tensor p = torch::zeros({static_cast<int64_t>(g.size())}).requires_grad_(true);
    p.mutable_grad() = torch::tensor(g);
    params.push_back(p);
  }
  params.push_back(torch::zeros({3}).requires_grad_(true));  // no gradient: skipped
  return params;
}

TEST(LossScaler, ScalesTheLossAndUnscalesTheGradientsExactly) {
  LossScaler s;
  EXPECT_EQ(s.scale(), 65536.0);
  const torch::Tensor loss = torch::tensor(1.5f);
  EXPECT_EQ(s.Scale(loss).item<float>(), 1.5f * 65536.0f);
  auto params = ParamsWithGrads({{65536.0f, -131072.0f}, {3.0f}});
  EXPECT_TRUE(s.Unscale(params));
  EXPECT_EQ(params[0].grad()[0].item<float>(), 1.0f);
  EXPECT_EQ(params[0].grad()[1].item<float>(), -2.0f);
  EXPECT_EQ(params[1].grad()[0].item<float>(), 3.0f / 65536.0f);
  EXPECT_FALSE(params[2].grad().defined());
}

TEST(LossScaler, OverflowBacksOffAndFiniteStepsGrowTheScale) {
  LossScaler::Options o;
  o.init_scale = 1024;
  o.growth_interval = 3;
  LossScaler s(o);
  auto inf = ParamsWithGrads({{1.0f}, {std::numeric_limits<float>::infinity()}});
  EXPECT_FALSE(s.Unscale(inf));
  auto nan = ParamsWithGrads({{std::numeric_limits<float>::quiet_NaN()}});
  EXPECT_FALSE(s.Unscale(nan));
  s.Update(true);
  EXPECT_EQ(s.scale(), 512.0);
  EXPECT_EQ(s.growth_tracker(), 0);
  s.Update(false);
  s.Update(false);
  EXPECT_EQ(s.scale(), 512.0);
  EXPECT_EQ(s.growth_tracker(), 2);
  s.Update(false);  // the third finite step in a row
  EXPECT_EQ(s.scale(), 1024.0);
  EXPECT_EQ(s.growth_tracker(), 0);
  s.Update(false);
  s.Update(true);  // an overflow resets the count
  EXPECT_EQ(s.scale(), 512.0);
  EXPECT_EQ(s.growth_tracker(), 0);

  LossScaler r(o);
  r.SetState(s.scale(), 2);
  r.Update(false);
  EXPECT_EQ(r.scale(), 1024.0);
  EXPECT_THROW(r.SetState(0, 0), std::invalid_argument);
  EXPECT_THROW(r.SetState(std::numeric_limits<double>::infinity(), 0), std::invalid_argument);
}

// The update half of a step (ApplyUpdate): an overflow of the scaled gradients skips the update and
// halves the scale; finite gradients are unscaled, clipped and applied as AdamW would apply them;
// a non-finite loss skips the update whatever the gradients.
TEST(ApplyUpdate, SkipsOverflowsAndNonFiniteLossesAndAppliesTheRest) {
  AdamWOptions ao;
  ao.weight_decay = 0;
  LossScaler::Options so;
  so.init_scale = 4;
  LossScaler scaler(so);
  auto params = ParamsWithGrads({{8.0f, std::numeric_limits<float>::infinity()}});
  AdamW opt(params, ao);
  UpdateResult r = ApplyUpdate(opt, &scaler, 1.0, 0.1, true);
  EXPECT_TRUE(r.overflow);
  EXPECT_FALSE(r.applied);
  EXPECT_EQ(scaler.scale(), 2.0);
  EXPECT_EQ(params[0][0].item<float>(), 0.0f);  // unchanged
  EXPECT_EQ(opt.state()[0].step, 0);

  params[0].mutable_grad() = torch::tensor({6.0f, -8.0f});  // unscaled by 2: (3, -4), norm 5, clipped to 1
  r = ApplyUpdate(opt, &scaler, 1.0, 0.1, true);
  EXPECT_FALSE(r.overflow);
  EXPECT_TRUE(r.applied);
  EXPECT_FLOAT_EQ(r.grad_norm, 5.0);
  EXPECT_EQ(opt.state()[0].step, 1);
  EXPECT_NEAR(params[0].grad()[0].item<float>(), 0.6f, 1e-6);  // unscaled and clipped in place
  EXPECT_NEAR(params[0].grad()[1].item<float>(), -0.8f, 1e-6);
  // The same gradients through a second AdamW give the same parameters.
  auto twin = ParamsWithGrads({{0.6f, -0.8f}});
  AdamW twin_opt(twin, ao);
  twin[0].mutable_grad() = params[0].grad().clone();
  twin_opt.Step(0.1);
  EXPECT_TRUE(torch::equal(params[0].detach(), twin[0].detach()));

  const torch::Tensor before = params[0].detach().clone();
  params[0].mutable_grad() = torch::tensor({1.0f, 1.0f});
  r = ApplyUpdate(opt, nullptr, 1.0, 0.1, false);  // a NaN loss, finite gradients
  EXPECT_FALSE(r.applied);
  EXPECT_TRUE(torch::equal(params[0].detach(), before));
  params[0].mutable_grad() = torch::tensor({1.0f, 1.0f});
  r = ApplyUpdate(opt, &scaler, 1.0, 0.1, false);  // the same with the scaler: skipped, the scale halved
  EXPECT_FALSE(r.applied);
  EXPECT_EQ(scaler.scale(), 1.0);
  EXPECT_TRUE(torch::equal(params[0].detach(), before));
  EXPECT_EQ(opt.state()[0].step, 1);
}

}  // namespace
}  // namespace fa::nets
