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

}  // namespace
}  // namespace fa::nets
