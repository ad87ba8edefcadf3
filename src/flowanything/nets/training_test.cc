// One official training step reproduced: loss, per-parameter gradient norms before clipping, the
// clip coefficient, the OneCycle learning rates, the loss after one AdamW step and the BatchNorm
// running statistics (../shared/data/reference/*/train_step*.json, grad_norms_step0*.json).
#include "flowanything/nets/training.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <cmath>
#include <map>

#include "flowanything/nets/checkpoint.h"
#include "flowanything/nets/raft.h"
#include "flowanything/nets/sea_raft.h"
#include "flowanything/nets/test_support.h"

namespace fa::nets {
namespace {

using testing::DeviceTol;
using testing::RefDir;
using testing::RefImage;
using testing::RefWeights;

nlohmann::json Json(const std::string& rel) { return nlohmann::json::parse(testing::ReadText(RefDir() + "/" + rel)); }

double Rel(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-30); }

struct StepCase {
  std::string model_dir, weights, step_json, grads_json;
  std::shared_ptr<FlowNet> net;
  bool freeze_bn = false;
  std::string prefix;  // of the reference names
};

void RunOfficialStep(StepCase c) {
  torch::set_num_threads(1);
  torch::manual_seed(0);
  const nlohmann::json ref = Json(c.model_dir + "/" + c.step_json);
  const nlohmann::json grads_ref = Json(c.model_dir + "/" + c.grads_json)["grad_l2"];
  const nlohmann::json& args = ref["args"];
  FlowNet& net = *c.net;
  LoadWeights(net, RefWeights(c.weights));
  net.to(testing::TestDevice());
  net.train();
  if (c.freeze_bn) net.FreezeBn();

  AdamWOptions ao;
  ao.weight_decay = args["wdecay"].get<double>();
  ao.eps = args["epsilon"].get<double>();
  AdamW opt(net.UniqueParameters(), ao);
  const int64_t total = args["num_steps"].get<int64_t>() + 100;
  const double max_lr = args["lr"].get<double>();
  const double lr0 = OneCycleLr(0, total, max_lr);
  EXPECT_LE(Rel(lr0, ref["lr_used_for_step0"].get<double>()), 1e-12);
  EXPECT_LE(Rel(OneCycleLr(1, total, max_lr), ref["lr_after_scheduler_step"].get<double>()), 1e-12);

  const testing::TrainBatch b = testing::ReferenceTrainBatch().To(testing::TestDevice());
  LossOptions lo;
  lo.gamma = args["gamma"].get<double>();
  ForwardOptions fo;
  fo.iters = args["iters"].get<int>();

  opt.ZeroGrad();
  SequenceLoss l0 = ComputeSequenceLoss(net, net.Forward(b.image1, b.image2, fo), b.flow, b.valid, lo);
  const double loss0 = l0.loss.item<double>();
  EXPECT_LE(Rel(loss0, ref["loss_step0"].get<double>()), DeviceTol(1e-5)) << loss0;
  if (ref.contains("metrics_step0")) {
    EXPECT_LE(Rel(l0.metrics.epe, ref["metrics_step0"]["epe"].get<double>()), DeviceTol(1e-4, 1, 1e-3));
    // On a GPU a pixel's error may cross 1 px or 3 px: 1e-3 is ~40 of the batch's 40,960 pixels.
    EXPECT_NEAR(l0.metrics.px1, ref["metrics_step0"]["1px"].get<double>(), DeviceTol(1e-6, 1, 1e-3));
    EXPECT_NEAR(l0.metrics.px3, ref["metrics_step0"]["3px"].get<double>(), DeviceTol(1e-6, 1, 1e-3));
  }
  l0.loss.backward();

  // Per-parameter gradient norms (the reference's acceptance rule: relative 1e-3 where the norm
  // is above 1e-3 of the largest, absolute 1e-5 of the largest elsewhere; on a GPU relative
  // kGpuGradRel and absolute 1e-4 of the largest).
  const double grad_rel = DeviceTol(1e-3, 1, testing::kGpuGradRel), grad_abs = DeviceTol(1e-5, 1, 1e-4);
  double worst_rel = 0;
  std::map<const void*, std::string> seen;
  double largest = 0;
  for (const auto& [name, g] : grads_ref.items()) largest = std::max(largest, g.get<double>());
  int compared = 0, large = 0;
  for (const auto& item : net.named_parameters()) {
    if (!seen.emplace(item.value().unsafeGetTensorImpl(), item.key()).second) continue;  // alias
    const std::string name = c.prefix + item.key();
    ASSERT_TRUE(grads_ref.contains(name)) << name;
    ASSERT_TRUE(item.value().grad().defined()) << name;
    const double mine = item.value().grad().norm().item<double>();
    const double theirs = grads_ref[name].get<double>();
    if (theirs > 1e-3 * largest) {
      EXPECT_LE(Rel(mine, theirs), grad_rel) << name << ": " << mine << " vs " << theirs;
      worst_rel = std::max(worst_rel, Rel(mine, theirs));
      ++large;
    } else {
      EXPECT_LE(std::abs(mine - theirs), grad_abs * largest) << name;
    }
    ++compared;
  }
  EXPECT_EQ(compared, static_cast<int>(grads_ref.size()));
  EXPECT_GT(large, compared / 3);

  const double total_norm = ClipGradNorm(opt.params(), args["clip"].get<double>());
  EXPECT_LE(Rel(total_norm, ref["grad_total_norm_before_clip"].get<double>()), DeviceTol(1e-4, 1, 1e-3));
  opt.Step(lr0);

  torch::Tensor loss1;
  {
    SequenceLoss l1 = ComputeSequenceLoss(net, net.Forward(b.image1, b.image2, fo), b.flow, b.valid, lo);
    loss1 = l1.loss.detach();
  }
  const double ref1 = ref["loss_step1"].get<double>();
  std::printf("[train-step] %-16s %-24s loss0 %.9g (ref %.9g, rel %.2g)  loss1 %.9g (ref %.9g, rel %.2g)  |g| %.6g  "
              "grad norms: worst rel %.2g (tol %.0e)\n",
              c.model_dir.c_str(), c.step_json.c_str(), loss0, ref["loss_step0"].get<double>(),
              Rel(loss0, ref["loss_step0"].get<double>()), loss1.item<double>(), ref1, Rel(loss1.item<double>(), ref1),
              total_norm, worst_rel, grad_rel);
  EXPECT_LE(Rel(loss1.item<double>(), ref1), DeviceTol(1e-4, 1, 1e-3));

  // BatchNorm running statistics after the two train-mode forwards (unchanged when frozen).
  const StateDict sd = ModuleStateDict(net);
  int buffers = 0;
  for (const auto& [name, value] : ref["bn_buffers_after_two_forwards"].items()) {
    const std::string key = name.substr(c.prefix.size());
    const torch::Tensor* t = sd.Find(key);
    ASSERT_NE(t, nullptr) << key;
    const double mine = t->to(torch::kDouble).sum().item<double>();
    const double theirs = value.get<double>();
    // The reference stores the sum of each buffer.
    EXPECT_LE(std::abs(mine - theirs), DeviceTol(1e-5, 1, 1e-4) * std::max(1.0, std::abs(theirs))) << key;
    ++buffers;
  }
  EXPECT_EQ(buffers, static_cast<int>(ref["bn_buffers_after_two_forwards"].size()));
}

TEST(OfficialTrainStep, RaftSmallChairs) {
  FA_REQUIRE_REF();
  RaftConfig cfg;
  cfg.small = true;
  RunOfficialStep({"raft_small_seed0", "raft_small_seed0.pth", "train_step_chairs.json", "grad_norms_step0_chairs.json",
                   std::make_shared<Raft>(cfg), false, "module."});
}
TEST(OfficialTrainStep, RaftChairsBatchStatistics) {
  FA_REQUIRE_REF();
  RunOfficialStep({"raft_full_seed0", "raft_full_seed0.pth", "train_step_chairs.json", "grad_norms_step0_chairs.json",
                   std::make_shared<Raft>(RaftConfig{}), false, "module."});
}
TEST(OfficialTrainStep, RaftThingsFrozenBn) {
  FA_REQUIRE_REF();
  RunOfficialStep({"raft_full_seed0", "raft_full_seed0.pth", "train_step_things.json", "grad_norms_step0_things.json",
                   std::make_shared<Raft>(RaftConfig{}), true, "module."});
}
TEST(OfficialTrainStep, SeaRaftS) {
  FA_REQUIRE_REF();
  RunOfficialStep({"sea_raft_S_seed0", "sea_raft_S_seed0.pth", "train_step.json", "grad_norms_step0.json",
                   std::make_shared<SeaRaft>(SeaRaftConfig::Preset("S")), false, ""});
}

TEST(OneCycle, OfficialShape) {
  // chairs: lr 4e-4, 100k steps (+100): 1.6e-5 at step 0, peak at 0.05 * 100100 - 1, ~0 at the end.
  EXPECT_DOUBLE_EQ(OneCycleLr(0, 100100, 4e-4), 1.6e-5);
  EXPECT_NEAR(OneCycleLr(1, 100100, 4e-4), 1.6076739e-5, 1e-12);
  EXPECT_DOUBLE_EQ(OneCycleLr(5004, 100100, 4e-4), 4e-4);
  EXPECT_NEAR(OneCycleLr(100099, 100100, 4e-4), 4e-4 / 25 / 1e4, 1e-15);
  EXPECT_LT(OneCycleLr(6000, 100100, 4e-4), 4e-4);
}

TEST(AdamW, StateRoundTripContinuesIdentically) {
  torch::manual_seed(3);
  auto make = [] { return torch::randn({5, 4}).set_requires_grad(true); };
  torch::Tensor a = make();
  torch::Tensor b = a.detach().clone().set_requires_grad(true);
  AdamWOptions o;
  o.weight_decay = 1e-4;
  AdamW oa({a}, o), ob({b}, o);
  auto step = [](AdamW& opt, torch::Tensor& p, int k) {
    opt.ZeroGrad();
    (p * p * (1.0 + k)).sum().backward();
    opt.Step(1e-2);
  };
  for (int k = 0; k < 3; ++k) step(oa, a, k), step(ob, b, k);
  // Rebuild b's optimizer from saved state: the continuation is bit-identical.
  std::vector<AdamW::ParamState> saved;
  for (const auto& s : ob.state()) saved.push_back({s.exp_avg.clone(), s.exp_avg_sq.clone(), s.step});
  AdamW oc({b}, o);
  oc.SetState(saved);
  for (int k = 3; k < 6; ++k) step(oa, a, k), step(oc, b, k);
  EXPECT_TRUE(torch::equal(a, b));
  EXPECT_EQ(oc.state()[0].step, 6);
  EXPECT_THROW(oc.SetState({}), std::invalid_argument);
}

TEST(ClipGradNorm, ScalesOnlyAboveTheLimit) {
  auto p = torch::zeros({2}).set_requires_grad(true);
  (p * torch::tensor({3.0f, 4.0f})).sum().backward();
  EXPECT_NEAR(ClipGradNorm({p}, 10.0), 5.0, 1e-6);
  EXPECT_NEAR(p.grad()[0].item<double>(), 3.0, 1e-6);
  EXPECT_NEAR(ClipGradNorm({p}, 1.0), 5.0, 1e-6);
  EXPECT_NEAR(p.grad().norm().item<double>(), 1.0, 1e-5);
}

}  // namespace
}  // namespace fa::nets
