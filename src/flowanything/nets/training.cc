#include "flowanything/nets/training.h"

#include <torch/torch.h>

#include <cmath>
#include <stdexcept>

#include "flowanything/nets/raft.h"
#include "flowanything/nets/sea_raft.h"
#include "flowanything/nets/torch_compat.h"

namespace fa::nets {
namespace {

torch::Tensor LossMask(const torch::Tensor& flow_gt, const torch::Tensor& valid, double max_flow) {
  const auto mag = torch::sum(flow_gt * flow_gt, 1).sqrt();
  return (valid >= 0.5) & (mag < max_flow);  // (N, H, W)
}

LossMetrics Metrics(const torch::Tensor& pred, const torch::Tensor& flow_gt, const torch::Tensor& mask) {
  torch::NoGradGuard no_grad;
  const auto d = pred.detach() - flow_gt;
  const auto epe = torch::sum(d * d, 1).sqrt().view(-1).index({mask.view(-1)});
  LossMetrics m;
  if (epe.numel() == 0) return m;
  m.epe = epe.mean().item<double>();
  m.px1 = (epe < 1).to(torch::kFloat).mean().item<double>();
  m.px3 = (epe < 3).to(torch::kFloat).mean().item<double>();
  m.px5 = (epe < 5).to(torch::kFloat).mean().item<double>();
  return m;
}

}  // namespace

SequenceLoss ComputeSequenceLoss(const FlowNet& net, const FlowOutput& out, const torch::Tensor& flow_gt,
                                 const torch::Tensor& valid, const LossOptions& options) {
  const auto& preds = out.flow_predictions;
  if (preds.empty()) throw std::invalid_argument("sequence loss: the forward pass returned no predictions");
  const auto mask = LossMask(flow_gt, valid, options.max_flow);
  const int n = static_cast<int>(preds.size());
  SequenceLoss result;
  torch::Tensor loss = torch::zeros({}, flow_gt.options());
  if (const auto* sea = dynamic_cast<const SeaRaft*>(&net)) {
    if (out.info_predictions.size() != preds.size())
      throw std::invalid_argument("SEA-RAFT loss: info predictions missing (train-mode forward needed)");
    const auto valid_mask = mask.unsqueeze(1);
    for (int i = 0; i < n; ++i) {
      const auto nll = SeaRaftMixtureNll(preds[i], out.info_predictions[i], flow_gt, sea->config());
      const auto m = (~torch::isnan(nll.detach())) & (~torch::isinf(nll.detach())) & valid_mask;
      // (mask * nll) would turn an inf/NaN entry into NaN: select instead.
      const auto term = torch::where(m, nll, torch::zeros_like(nll)).sum() / m.sum();
      loss = loss + std::pow(options.gamma, n - i - 1) * term;
    }
  } else {
    const auto m = mask.unsqueeze(1);
    for (int i = 0; i < n; ++i)
      loss = loss + std::pow(options.gamma, n - i - 1) * (m * (preds[i] - flow_gt).abs()).mean();
  }
  result.loss = loss;
  result.metrics = Metrics(preds.back(), flow_gt, mask);
  return result;
}

double OneCycleLr(int64_t step, int64_t total_steps, double max_lr, double pct_start, double div_factor,
                  double final_div_factor) {
  const double initial = max_lr / div_factor;
  const double min_lr = initial / final_div_factor;
  const double end1 = pct_start * static_cast<double>(total_steps) - 1;
  const double end2 = static_cast<double>(total_steps) - 1;
  const double s = static_cast<double>(step);
  // torch.optim.lr_scheduler.OneCycleLR.get_lr: the first phase whose end_step >= step (or the last).
  if (s <= end1) return (max_lr - initial) * (s / end1) + initial;
  return (min_lr - max_lr) * ((s - end1) / (end2 - end1)) + max_lr;
}

double ClipGradNorm(const std::vector<torch::Tensor>& params, double max_norm) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> grads, norms;
  for (const auto& p : params)
    if (p.grad().defined()) grads.push_back(p.grad());
  if (grads.empty()) return 0;
  for (const auto& g : grads) norms.push_back(torch::norm(g.detach(), 2));
  const auto total = torch::norm(torch::stack(norms), 2);
  const auto coef = torch::clamp_max(max_norm / (total + 1e-6), 1.0);
  for (auto& g : grads) g.detach().mul_(coef);
  return total.item<double>();
}

AdamW::AdamW(std::vector<torch::Tensor> params, AdamWOptions options)
    : params_(std::move(params)), options_(options), state_(params_.size()) {}

void AdamW::ZeroGrad() {
  for (auto& p : params_)
    if (p.grad().defined()) {
      p.mutable_grad().detach_();
      p.mutable_grad().zero_();
    }
}

void AdamW::Step(double lr) {
  torch::NoGradGuard no_grad;
  const double b1 = options_.beta1, b2 = options_.beta2;
  for (size_t i = 0; i < params_.size(); ++i) {
    auto& p = params_[i];
    if (!p.grad().defined()) continue;
    const auto& grad = p.grad();
    ParamState& s = state_[i];
    if (!s.exp_avg.defined()) {
      s.exp_avg = torch::zeros_like(p, torch::MemoryFormat::Preserve);
      s.exp_avg_sq = torch::zeros_like(p, torch::MemoryFormat::Preserve);
    }
    s.step += 1;
    // torch/optim/adamw.py _single_tensor_adamw (torch 1.13), op for op.
    p.mul_(1 - lr * options_.weight_decay);
    s.exp_avg.mul_(b1).add_(grad, 1 - b1);
    s.exp_avg_sq.mul_(b2).addcmul_(grad, grad, 1 - b2);
    const double step = static_cast<double>(s.step);
    const double bias_correction1 = 1 - std::pow(b1, step);
    const double bias_correction2 = 1 - std::pow(b2, step);
    const double step_size = lr / bias_correction1;
    const double bias_correction2_sqrt = std::sqrt(bias_correction2);
    const auto denom = (s.exp_avg_sq.sqrt() / bias_correction2_sqrt).add_(options_.eps);
    p.addcdiv_(s.exp_avg, denom, -step_size);
  }
}

void AdamW::SetState(std::vector<ParamState> state) {
  if (state.size() != params_.size())
    throw std::invalid_argument("AdamW state: " + std::to_string(state.size()) + " entries for " +
                                std::to_string(params_.size()) + " parameters");
  for (size_t i = 0; i < state.size(); ++i) {
    const auto& s = state[i];
    if (s.exp_avg.defined() != s.exp_avg_sq.defined() ||
        (s.exp_avg.defined() && (s.exp_avg.sizes() != params_[i].sizes() || s.exp_avg_sq.sizes() != params_[i].sizes())))
      throw std::invalid_argument("AdamW state: entry " + std::to_string(i) + " does not match its parameter's shape");
  }
  for (size_t i = 0; i < state.size(); ++i) {
    auto& s = state[i];
    if (!s.exp_avg.defined() || s.exp_avg.device() == params_[i].device()) continue;
    s.exp_avg = s.exp_avg.to(params_[i].device());
    s.exp_avg_sq = s.exp_avg_sq.to(params_[i].device());
  }
  state_ = std::move(state);
}

bool LossScaler::Unscale(const std::vector<torch::Tensor>& params) const {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> finite;
  for (const auto& p : params) {
    if (!p.grad().defined()) continue;
    p.grad().detach().mul_(1.0 / scale_);  // GradScaler multiplies by the reciprocal too
    finite.push_back(torch::isfinite(p.grad()).all());
  }
  return finite.empty() || torch::stack(finite).all().item<bool>();
}

void LossScaler::Update(bool found_inf) {
  if (found_inf) {
    scale_ *= options_.backoff_factor;
    growth_tracker_ = 0;
  } else if (++growth_tracker_ == options_.growth_interval) {
    scale_ *= options_.growth_factor;
    growth_tracker_ = 0;
  }
}

void LossScaler::SetState(double scale, int64_t growth_tracker) {
  if (!(scale > 0) || !std::isfinite(scale) || growth_tracker < 0)
    throw std::invalid_argument("loss scaler state: scale " + std::to_string(scale) + ", growth " +
                                std::to_string(growth_tracker));
  scale_ = scale;
  growth_tracker_ = growth_tracker;
}

SequenceLoss BackwardPass(FlowNet& net, AdamW& optimizer, const torch::Tensor& image1, const torch::Tensor& image2,
                          const torch::Tensor& flow_gt, const torch::Tensor& valid, const ForwardOptions& forward,
                          const LossOptions& loss, at::ScalarType amp, const LossScaler* scaler) {
  optimizer.ZeroGrad();
  FlowOutput out;
  {
    compat::AutocastScope autocast(image1.device().type(), amp);
    out = net.Forward(image1, image2, forward);
  }
  SequenceLoss l = ComputeSequenceLoss(net, out, flow_gt, valid, loss);
  (scaler ? scaler->Scale(l.loss) : l.loss).backward();
  return l;
}

UpdateResult ApplyUpdate(AdamW& optimizer, LossScaler* scaler, double max_norm, double lr, bool loss_finite) {
  UpdateResult r;
  const std::vector<torch::Tensor>& params = optimizer.params();
  if (scaler) r.overflow = !scaler->Unscale(params);
  r.grad_norm = ClipGradNorm(params, max_norm);
  r.applied = loss_finite && std::isfinite(r.grad_norm) && !r.overflow;
  if (scaler) scaler->Update(!r.applied);
  if (r.applied) optimizer.Step(lr);
  return r;
}

}  // namespace fa::nets
