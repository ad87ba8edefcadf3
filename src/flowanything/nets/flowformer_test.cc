// FlowFormer++ against the reference outputs of the official PyTorch code
// (shared/data/reference/flowformerpp/), the official one-step training reference, checkpoint
// errors, structure, and the tiled evaluation (tiling.h).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "flowanything/nets/checkpoint.h"
#include "flowanything/nets/flow_net.h"
#include "flowanything/nets/flowformer.h"
#include "flowanything/nets/numerics.h"
#include "flowanything/nets/test_support.h"
#include "flowanything/nets/tiling.h"
#include "flowanything/nets/training.h"

namespace fa::nets {
namespace {

using testing::DeviceTol;
using testing::DevImage;
using testing::MaxAbs;
using testing::MaxAbsDiff;
using testing::RefDir;
using testing::RefImage;
using testing::TempDir;

const char kModel[] = "flowformerpp";

nlohmann::json Json(const std::string& rel) { return nlohmann::json::parse(testing::ReadText(RefDir() + "/" + rel)); }
double Rel(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-30); }

// The decompressed reference checkpoint (keys with "module."), once per process.
std::string FfppWeights() {
  const auto out = TempDir() / "flowformerpp_seed0.pth";
  if (!std::filesystem::exists(out)) {
    const std::string cmd =
        "xz -dc '" + RefDir() + "/flowformerpp/flowformerpp_seed0.pth.xz' > '" + out.string() + "'";
    if (std::system(cmd.c_str()) != 0) throw std::runtime_error("could not decompress: " + cmd);
  }
  return out.string();
}

// The same weights re-saved without the DataParallel prefix.
std::string FfppWeightsNoPrefix() {
  const auto out = TempDir() / "flowformerpp_seed0_noprefix.pth";
  if (!std::filesystem::exists(out)) {
    StateDict sd = ReadCheckpoint(FfppWeights());
    for (auto& e : sd.entries) {
      if (e.first.rfind("module.", 0) == 0) e.first = e.first.substr(7);
    }
    sd.metadata.clear();
    WritePth(sd, out.string());
  }
  return out.string();
}

torch::Tensor Ref(const std::string& file) { return testing::LoadNpy(RefDir() + "/" + kModel + "/" + file); }

void Report(const std::string& what, const std::string& entry, double diff, double tol) {
  std::printf("[ref] flowformerpp%-4s %-48s max|diff| %.3g (tol %.1e)\n", what.c_str(), entry.c_str(), diff, tol);
}

// ------------------------------------------------------------------------------------------------
// Forward references

// fast: every forward with fast numerics (numerics.h), against the same references and tolerances.
void RunForwardReference(const std::string& weights, const std::string& tag, bool intermediates, bool fast = false) {
  torch::set_num_threads(1);
  const FastNumericsScope numerics(fast);
  auto net = MakeFlowNet("flowformer++");
  LoadWeights(*net, weights);
  net->to(testing::TestDevice());
  const auto index = Json(std::string(kModel) + "/forward_index.json");

  // Train mode (the list of 12) on sintel with the trace, eval mode for the others; the official
  // code computes the same tensors in both modes.
  torch::NoGradGuard no_grad;
  std::map<std::string, FlowOutput> runs;
  ForwardTrace trace;
  auto run = [&](const std::string& input, const std::string& fn) -> const FlowOutput& {
    const std::string key = input + "/" + fn;
    auto it = runs.find(key);
    if (it != runs.end()) return it->second;
    const auto i1 = DevImage(input, 1), i2 = DevImage(input, 2);
    FlowOutput out;
    if (fn == "ffpp_padded") {
      EstimateOptions eo;  // sintel mode, replicate: visualize_flow.compute_flow
      eo.exact = !fast;
      out = Estimate(*net, i1, i2, eo);
    } else {
      ForwardOptions fo;
      if (fn == "ffpp_list") {
        net->train();
        if (input == "sintel_alley_128x160") fo.trace = &trace;
      } else {
        net->eval();
      }
      out = net->Forward(i1, i2, fo);
    }
    return runs.emplace(key, out).first->second;
  };

  int checked = 0;
  for (const auto& e : index["entries"]) {
    if (e["recipe"].is_null()) continue;
    const auto& r = e["recipe"];
    const std::string fn = r["fn"];
    const FlowOutput& out = run(e["input"], fn);
    torch::Tensor ours;
    bool low = false;
    if (fn == "ffpp_list") {
      ASSERT_EQ(out.flow_predictions.size(), 12u);
      ours = out.flow_predictions.at(r["index"].get<int>());
    } else if (r["output"] == "flow_low") {
      ours = out.flow_low;
      low = true;
    } else {
      ours = out.flow;
    }
    const torch::Tensor ref = Ref(e["file"].get<std::string>());
    ASSERT_EQ(ours.sizes(), ref.sizes()) << e["name"];
    const double diff = MaxAbsDiff(ours, ref);
    const double tol = DeviceTol(low ? 5e-5 : 1e-4, MaxAbs(ref));
    Report(tag, e["name"], diff, tol);
    EXPECT_LE(diff, tol) << e["name"];
    ++checked;
  }
  EXPECT_EQ(checked, 18);
  if (!intermediates) return;

  // Per-iteration hooks (no recipe): flow_low and delta_flow at 1/8, every iteration.
  run("sintel_alley_128x160", "ffpp_list");
  ASSERT_EQ(trace.flow_low.size(), 12u);
  for (int k = 0; k < 12; ++k) {
    char a[64], b[64];
    std::snprintf(a, sizeof a, "iters12_flow_low_itr%02d", k);
    std::snprintf(b, sizeof b, "iters12_delta_flow_itr%02d", k);
    for (const auto& [name, t] : {std::pair<std::string, torch::Tensor>{a, trace.flow_low[k]}, {b, trace.delta_flow[k]}}) {
      const torch::Tensor ref = Ref(std::string("forward/sintel_alley_128x160/") + name + ".npy");
      const double diff = MaxAbsDiff(t, ref);
      const double tol = DeviceTol(5e-5, MaxAbs(ref));
      Report(tag, "sintel_alley_128x160/" + name, diff, tol);
      EXPECT_LE(diff, tol) << name;
    }
  }
  // Recorded intermediates: max |diff| <= 1e-5 * max |ref|.
  std::map<std::string, torch::Tensor> inter = trace.named;
  inter["cost_global_itr00"] = trace.cost_global.at(0);
  inter["cost_global_itr01"] = trace.cost_global.at(1);
  inter["corr_itr00"] = trace.corr.at(0);
  inter["corr_itr01"] = trace.corr.at(1);
  int n_inter = 0;
  for (const char* name : {"context_encoder_out", "feat_encoder_img1", "feat_encoder_img2", "cost_maps",
                           "patch_embed_tokens", "cost_memory", "decoder_context_proj", "gma_attention",
                           "cost_global_itr00", "cost_global_itr01", "corr_itr00", "corr_itr01"}) {
    const torch::Tensor ref = Ref(std::string("forward/sintel_alley_128x160/") + name + ".npy");
    ASSERT_TRUE(inter.count(name)) << name;
    const torch::Tensor& ours = inter[name];
    ASSERT_EQ(ours.sizes(), ref.sizes()) << name;
    const double diff = MaxAbsDiff(ours, ref);
    const double tol = DeviceTol(1e-5 * MaxAbs(ref), MaxAbs(ref), testing::kGpuIntermediateRel);
    Report(tag, std::string("intermediate ") + name, diff, tol);
    EXPECT_LE(diff, tol) << name;
    ++n_inter;
  }
  EXPECT_EQ(n_inter, 12);
  EXPECT_TRUE(trace.fnet_fmap1.is_same(trace.named["feat_encoder_img1"]));
  EXPECT_TRUE(trace.cnet_out.is_same(trace.named["context_encoder_out"]));
}

TEST(FlowFormerReference, FromDataParallelPth) {
  FA_REQUIRE_REF();
  RunForwardReference(FfppWeights(), "", true);
}

TEST(FlowFormerReference, FromPthWithoutPrefix) {
  FA_REQUIRE_REF();
  RunForwardReference(FfppWeightsNoPrefix(), "/np", false);
}

TEST(FlowFormerReference, FastNumerics) {
  FA_REQUIRE_REF();
  RunForwardReference(FfppWeights(), "/fast", true, true);
}

// ------------------------------------------------------------------------------------------------
// Training step (train_step_things.json, grad_norms_step0_things.json)

TEST(FlowFormerTrainStep, Things) {
  FA_REQUIRE_REF();
  torch::set_num_threads(1);
  const nlohmann::json ref = Json(std::string(kModel) + "/train_step_things.json");
  const nlohmann::json grads_ref = Json(std::string(kModel) + "/grad_norms_step0_things.json")["grad_l2"];
  const auto& tr = ref["cfg"]["trainer"];
  auto net = MakeFlowNet("flowformer++");
  LoadWeights(*net, FfppWeights());
  net->to(testing::TestDevice());
  net->train();

  AdamWOptions ao;
  ao.weight_decay = tr["adamw_decay"].get<double>();
  ao.eps = tr["epsilon"].get<double>();
  AdamW opt(net->UniqueParameters(), ao);
  const int64_t total = tr["num_steps"].get<int64_t>() + 100;
  const double max_lr = tr["canonical_lr"].get<double>();
  const double lr0 = OneCycleLr(0, total, max_lr);
  EXPECT_LE(Rel(lr0, ref["lr_used_for_step0"].get<double>()), 1e-12);
  EXPECT_LE(Rel(OneCycleLr(1, total, max_lr), ref["lr_after_scheduler_step"].get<double>()), 1e-12);

  const testing::TrainBatch b = testing::ReferenceTrainBatch().To(testing::TestDevice());
  LossOptions lo;
  lo.gamma = ref["cfg"]["gamma"].get<double>();
  lo.max_flow = ref["cfg"]["max_flow"].get<double>();
  opt.ZeroGrad();
  const FlowOutput out0 = net->Forward(b.image1, b.image2);
  ASSERT_EQ(out0.flow_predictions.size(), 12u);
  SequenceLoss l0 = ComputeSequenceLoss(*net, out0, b.flow, b.valid, lo);
  const double loss0 = l0.loss.item<double>();
  EXPECT_LE(Rel(loss0, ref["loss_step0"].get<double>()), DeviceTol(1e-5)) << loss0;
  EXPECT_LE(Rel(l0.metrics.epe, ref["metrics_step0"]["epe"].get<double>()), DeviceTol(1e-4, 1, 1e-3));
  EXPECT_NEAR(l0.metrics.px1, ref["metrics_step0"]["1px"].get<double>(), DeviceTol(1e-6, 1, 1e-3));
  EXPECT_NEAR(l0.metrics.px3, ref["metrics_step0"]["3px"].get<double>(), DeviceTol(1e-6, 1, 1e-3));
  EXPECT_NEAR(l0.metrics.px5, ref["metrics_step0"]["5px"].get<double>(), DeviceTol(1e-6, 1, 1e-3));
  l0.loss.backward();

  // Gradient norms before clipping: relative 1e-3 where above 1e-3 of the largest, absolute 1e-5 of
  // the largest elsewhere (this covers the attention key biases, whose true gradient is 0). The
  // never-used tensors get no gradient.
  std::set<std::string> no_grad_ref;
  for (const auto& name : ref["params_without_grad"]) no_grad_ref.insert(name.get<std::string>());
  double largest = 0;
  for (const auto& [name, g] : grads_ref.items()) largest = std::max(largest, g.get<double>());
  int compared = 0, large = 0, without = 0;
  double worst_rel = 0;
  const double grad_rel = DeviceTol(1e-3, 1, testing::kGpuGradRel), grad_abs = DeviceTol(1e-5, 1, 1e-4);
  std::string worst;
  for (const auto& item : net->named_parameters()) {
    const std::string name = "module." + item.key();
    if (!item.value().grad().defined()) {
      EXPECT_TRUE(no_grad_ref.count(name)) << name << " has no gradient";
      ++without;
      continue;
    }
    EXPECT_FALSE(no_grad_ref.count(name)) << name << " should have no gradient";
    ASSERT_TRUE(grads_ref.contains(name)) << name;
    // The reference norms are float64 (a float32 norm of a 1M-element gradient is off by ~5e-5).
    const double mine = item.value().grad().to(torch::kFloat64).norm().item<double>();
    const double theirs = grads_ref[name].get<double>();
    if (theirs > 1e-3 * largest) {
      EXPECT_LE(Rel(mine, theirs), grad_rel) << name << ": " << mine << " vs " << theirs;
      if (Rel(mine, theirs) > worst_rel) worst_rel = Rel(mine, theirs), worst = name;
      ++large;
    } else {
      EXPECT_LE(std::abs(mine - theirs), grad_abs * largest) << name << ": " << mine << " vs " << theirs;
    }
    ++compared;
  }
  EXPECT_EQ(without, static_cast<int>(no_grad_ref.size()));
  EXPECT_GE(large, 50);

  const double total_norm = ClipGradNorm(opt.params(), tr["clip"].get<double>());
  EXPECT_LE(Rel(total_norm, ref["grad_total_norm_before_clip"].get<double>()), DeviceTol(1e-4, 1, 1e-3));
  opt.Step(lr0);
  double loss1 = 0;
  {
    torch::NoGradGuard no_grad;
    loss1 = ComputeSequenceLoss(*net, net->Forward(b.image1, b.image2), b.flow, b.valid, lo).loss.item<double>();
  }
  const double ref1 = ref["loss_step1"].get<double>();
  std::printf("[train-step] flowformerpp things loss0 %.9g (ref %.9g, rel %.2g)  |g| %.6g (ref %.6g)  "
              "loss1 %.9g (ref %.9g, rel %.2g); %d grad norms compared (%d large, worst rel %.2g at %s)\n",
              loss0, ref["loss_step0"].get<double>(), Rel(loss0, ref["loss_step0"].get<double>()), total_norm,
              ref["grad_total_norm_before_clip"].get<double>(), loss1, ref1, Rel(loss1, ref1), compared, large,
              worst_rel, worst.c_str());
  EXPECT_LE(Rel(loss1, ref1), DeviceTol(1e-4, 1, 1e-3));
}

// ------------------------------------------------------------------------------------------------
// Structure, checkpoints, API

struct KeyRow {
  std::string name;
  std::vector<int64_t> shape;
};
std::vector<KeyRow> ReadKeys() {
  std::ifstream in(RefDir() + "/" + kModel + "/keys.tsv");
  std::vector<KeyRow> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ss(line);
    std::string name, shape;
    std::getline(ss, name, '\t');
    std::getline(ss, shape, '\t');
    KeyRow r{name, {}};
    std::stringstream sh(shape);
    std::string d;
    while (std::getline(sh, d, 'x')) r.shape.push_back(std::stoll(d));
    rows.push_back(r);
  }
  return rows;
}

TEST(FlowFormerStructure, ParameterCountAndKeys) {
  auto net = MakeFlowNet("flowformer++");
  EXPECT_EQ(net->ParameterCount(), 16152338);
  const StateDict sd = ModuleStateDict(*net);
  EXPECT_EQ(sd.entries.size(), 415u);
  EXPECT_EQ(net->named_parameters().size(), 414u);
  const torch::Tensor* rel = sd.Find("memory_decoder.att.pos_emb.rel_ind");
  ASSERT_NE(rel, nullptr);
  EXPECT_EQ(rel->scalar_type(), torch::kLong);
  EXPECT_EQ((*rel)[0][0].item<int64_t>(), 159);
  EXPECT_EQ((*rel)[0][159].item<int64_t>(), 318);
  EXPECT_EQ(net->Name(), "flowformer++");
  EXPECT_EQ(net->CheckpointPrefix(), "module.");
  EXPECT_EQ(net->DefaultIters(), 12);
  EXPECT_FALSE(net->PadsInternally());
  for (const char* alias : {"flowformerpp", "FlowFormer-PP", "flowformer_pp"}) {
    EXPECT_EQ(MakeFlowNet(alias)->Name(), "flowformer++") << alias;
  }
  if (!testing::HaveRef()) return;
  // Names, shapes and order == keys.tsv (without "module.").
  const auto rows = ReadKeys();
  ASSERT_EQ(rows.size(), sd.entries.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ("module." + sd.entries[i].first, rows[i].name) << "entry " << i;
    EXPECT_EQ(sd.entries[i].second.sizes().vec(), rows[i].shape) << rows[i].name;
  }
}

// Expects CheckpointError whose message contains the file path and every `needles`.
void ExpectLoadError(FlowNet& net, const std::string& path, const std::vector<std::string>& needles) {
  try {
    LoadWeights(net, path);
    ADD_FAILURE() << "no exception for " << path;
  } catch (const CheckpointError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    for (const auto& n : needles) EXPECT_NE(msg.find(n), std::string::npos) << "'" << n << "' not in: " << msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type for " << path << ": " << e.what();
  }
}

TEST(FlowFormerCheckpoint, MissingExtraAndMisshapedKeys) {
  auto net = MakeFlowNet("flowformer++");
  StateDict sd = ModuleStateDict(*net);
  for (auto& e : sd.entries) e.first = "module." + e.first;
  sd.metadata.clear();
  const std::string dir = (TempDir() / "ffpp_bad").string();
  std::filesystem::create_directories(dir);
  {
    StateDict s = sd;
    const std::string key = s.entries[100].first;
    s.entries.erase(s.entries.begin() + 100);
    const std::string path = dir + "/missing.pth";
    WritePth(s, path);
    ExpectLoadError(*net, path, {"missing", key.substr(7)});
  }
  {
    StateDict s = sd;
    s.entries.emplace_back("module.memory_decoder.extra.weight", torch::zeros({3}));
    const std::string path = dir + "/extra.pth";
    WritePth(s, path);
    ExpectLoadError(*net, path, {"unexpected", "memory_decoder.extra.weight"});
  }
  {
    StateDict s = sd;
    const std::string key = "module.memory_decoder.update_block.aggregator.gamma";
    for (auto& e : s.entries)
      if (e.first == key) e.second = torch::zeros({2});
    const std::string path = dir + "/shape.pth";
    WritePth(s, path);
    ExpectLoadError(*net, path, {"wrong shapes", "memory_decoder.update_block.aggregator.gamma", "found [2]"});
  }
  {  // the weights saved by SaveWeights carry "module." and load back
    const std::string path = dir + "/roundtrip.pth";
    SaveWeights(*net, path);
    const StateDict back = ReadCheckpoint(path);
    ASSERT_EQ(back.entries.size(), 415u);
    EXPECT_EQ(back.entries[0].first.rfind("module.", 0), 0u);
    auto other = MakeFlowNet("flowformer++");
    LoadWeights(*other, path);
    EXPECT_TRUE(torch::equal(ModuleStateDict(*other).entries[0].second, ModuleStateDict(*net).entries[0].second));
  }
}

TEST(FlowFormerApi, SizeChecksAndPadding) {
  torch::set_num_threads(1);
  auto net = MakeFlowNet("flowformer++");
  net->eval();
  torch::NoGradGuard no_grad;
  const auto odd = torch::rand({1, 3, 36, 44}) * 255;
  EXPECT_THROW(net->Forward(odd, odd), std::invalid_argument);  // not multiples of 8
  const auto small = torch::rand({1, 3, 24, 64}) * 255;
  EXPECT_THROW(net->Forward(small, small), std::invalid_argument);  // under 32 px
  EXPECT_THROW(Estimate(*net, small, small), std::invalid_argument);
  try {
    Estimate(*net, small, small);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("32 px"), std::string::npos) << e.what();
  }
  // 30x41 pads to 32x48 (replicate, sintel mode): accepted, outputs at the input size.
  const auto a = torch::rand({1, 3, 30, 41}) * 255, b = torch::rand({1, 3, 30, 41}) * 255;
  const FlowOutput out = Estimate(*net, a, b);
  EXPECT_EQ(out.flow.sizes(), (std::vector<int64_t>{1, 2, 30, 41}));
  EXPECT_EQ(out.flow_low.sizes(), (std::vector<int64_t>{1, 2, 4, 6}));
  EXPECT_EQ(out.flow_predictions.size(), 1u);  // inference: the final prediction only
  EXPECT_TRUE(torch::isfinite(out.flow).all().item<bool>());
  EstimateOptions all;
  all.all_predictions = true;
  const FlowOutput every = Estimate(*net, a, b, all);
  ASSERT_EQ(every.flow_predictions.size(), 12u);
  EXPECT_TRUE(torch::equal(every.flow, out.flow));
}

TEST(FlowFormerApi, TrainModeBackwardAndWarmStart) {
  torch::set_num_threads(1);
  auto net = MakeFlowNet("flowformer++");
  net->train();
  const auto i1 = torch::rand({1, 3, 32, 40}) * 255, i2 = torch::rand({1, 3, 32, 40}) * 255;
  ForwardOptions fo;
  fo.iters = 2;
  fo.flow_init = torch::ones({1, 2, 4, 5});
  const FlowOutput out = net->Forward(i1, i2, fo);
  ASSERT_EQ(out.flow_predictions.size(), 2u);
  torch::Tensor loss = torch::zeros({});
  for (const auto& f : out.flow_predictions) loss = loss + f.abs().mean();
  loss.backward();
  int with_grad = 0;
  for (const auto& p : net->UniqueParameters()) with_grad += p.grad().defined();
  EXPECT_EQ(with_grad, 414 - 12);  // all but the never-used tensors
}

// The on-demand path (never the all-pairs volume; chunks of 96 of the 320 source pixels, the last
// one short) against the all-pairs forward on the reference weights and input: every prediction.
TEST(FlowFormerOnDemand, MatchesAllPairs) {
  FA_REQUIRE_REF();
  torch::set_num_threads(1);
  torch::NoGradGuard no_grad;
  FlowFormerConfig cfg;
  cfg.on_demand_chunk = 96;
  FlowFormer net(cfg);
  LoadWeights(net, FfppWeights());
  net.to(testing::TestDevice());
  net.eval();
  const torch::Tensor i1 = DevImage("sintel_alley_128x160", 1), i2 = DevImage("sintel_alley_128x160", 2);
  const FlowOutput all = net.Forward(i1, i2);
  ForwardOptions fo;
  fo.corr = CorrImpl::kOnDemand;
  const FlowOutput lean = net.Forward(i1, i2, fo);
  ASSERT_EQ(lean.flow_predictions.size(), all.flow_predictions.size());
  double worst = 0;
  for (size_t k = 0; k < all.flow_predictions.size(); ++k)
    worst = std::max(worst, MaxAbsDiff(lean.flow_predictions[k], all.flow_predictions[k]));
  std::printf("FlowFormer++ on-demand vs all-pairs: max |diff| %.3g px over 12 predictions (final |flow| max %.1f)\n", worst,
              MaxAbs(all.flow));
  EXPECT_LE(worst, DeviceTol(1e-3, MaxAbs(all.flow)));
  EXPECT_GT(MaxAbs(all.flow), 1.0);  // a real flow, not zeros on both sides
}

// Whole-image attentions computed a few query rows at a time (a limit of 1000 scores: every
// global attention and GMA's are chunked at 128x160) give the whole-attention forward.
TEST(FlowFormerOnDemand, ChunkedAttentionsMatchWhole) {
  FA_REQUIRE_REF();
  torch::set_num_threads(1);
  torch::NoGradGuard no_grad;
  FlowFormer whole;
  FlowFormerConfig cfg;
  cfg.max_attention_scores = 1000;
  FlowFormer chunked(cfg);
  for (FlowFormer* net : {&whole, &chunked}) {
    LoadWeights(*net, FfppWeights());
    net->to(testing::TestDevice());
    net->eval();
  }
  const torch::Tensor i1 = DevImage("sintel_alley_128x160", 1), i2 = DevImage("sintel_alley_128x160", 2);
  const FlowOutput a = whole.Forward(i1, i2), b = chunked.Forward(i1, i2);
  double worst = 0;
  for (size_t k = 0; k < a.flow_predictions.size(); ++k)
    worst = std::max(worst, MaxAbsDiff(a.flow_predictions[k], b.flow_predictions[k]));
  std::printf("FlowFormer++ chunked vs whole attentions: max |diff| %.3g px over 12 predictions\n", worst);
  EXPECT_LE(worst, DeviceTol(1e-4, MaxAbs(a.flow)));
  cfg.max_attention_scores = 0;
  EXPECT_THROW(FlowFormer{cfg}, std::invalid_argument);
}

// ------------------------------------------------------------------------------------------------
// Tiling (evaluate_FlowFormer_tile.py)

std::vector<std::pair<int64_t, int64_t>> Pairs(const std::vector<TileOrigin>& g) {
  std::vector<std::pair<int64_t, int64_t>> v;
  for (const auto& t : g) v.emplace_back(t.y, t.x);
  return v;
}

TEST(FlowFormerTiling, OfficialGridAndWeights) {
  using P = std::vector<std::pair<int64_t, int64_t>>;
  // Sintel 436x1024 with 432x960 tiles: rows [0, 4], columns [0, 64].
  EXPECT_EQ(Pairs(TileGrid(436, 1024)), (P{{0, 0}, {0, 64}, {4, 0}, {4, 64}}));
  // KITTI padded to 432x1242: the official rows [0, 0] collapse to one; columns [0, 282].
  EXPECT_EQ(Pairs(TileGrid(432, 1242)), (P{{0, 0}, {0, 282}}));
  // validate_kitti: 376x720 tiles on 376x1242: columns [0, 522].
  TileOptions k;
  k.tile_h = 376;
  k.tile_w = 720;
  EXPECT_EQ(Pairs(TileGrid(376, 1242, k)), (P{{0, 0}, {0, 522}}));
  // A long image: range(0, 2000, 940) = [0, 940, 1880] -> last flush at 1040.
  EXPECT_EQ(Pairs(TileGrid(432, 2000)), (P{{0, 0}, {0, 940}, {0, 1040}}));
  EXPECT_THROW(TileGrid(400, 1000), std::invalid_argument);
  TileOptions bad;
  bad.tile_w = 100;
  EXPECT_THROW(TileGrid(432, 1000, bad), std::invalid_argument);

  const torch::Tensor w = TileWeights();
  ASSERT_EQ(w.sizes(), (std::vector<int64_t>{432, 960}));
  const double denorm = 1.0 / (0.05 * std::sqrt(2 * M_PI));
  EXPECT_NEAR(w[216][480].item<double>(), denorm, 1e-12);  // the centre: u = v = 0
  const double u = 0.0 / 432 - 0.5, v = 10.0 / 960 - 0.5;
  EXPECT_NEAR(w[0][10].item<double>() / (denorm * std::exp(-0.5 * (u * u + v * v) / 0.0025)), 1.0, 1e-12);
}

// A smooth flow field of absolute image coordinates.
torch::Tensor SmoothFlow(int64_t n, int64_t y0, int64_t x0, int64_t h, int64_t w) {
  const auto o = torch::TensorOptions().dtype(torch::kFloat64);
  const auto ys = torch::arange(y0, y0 + h, o).view({h, 1}).expand({h, w});
  const auto xs = torch::arange(x0, x0 + w, o).view({1, w}).expand({h, w});
  const auto u = 3 * torch::sin(xs / 37.0) + 0.01 * ys;
  const auto v = 2 * torch::cos(ys / 23.0) - 0.02 * xs;
  return torch::stack({u, v}, 0).unsqueeze(0).expand({n, 2, h, w}).to(torch::kFloat32).contiguous();
}

TEST(FlowFormerTiling, BlendHasNoSeams) {
  TileOptions o;
  o.tile_h = 64;
  o.tile_w = 96;
  const int64_t h = 150, w = 250;  // 3 x 4 tiles (rows 0, 44, 86; columns 0, 76, 152, 154)
  const auto img = torch::zeros({2, 3, h, w});
  int calls = 0;
  // Every tile returns the exact smooth field at its position: the blend must reproduce it.
  const torch::Tensor blended = BlendTiles(img, img, o, [&](const torch::Tensor& t1, const torch::Tensor&, const TileOrigin& t) {
    ++calls;
    return SmoothFlow(t1.size(0), t.y, t.x, t1.size(2), t1.size(3));
  });
  EXPECT_EQ(calls, static_cast<int>(TileGrid(h, w, o).size()));
  EXPECT_EQ(calls, 12);
  const torch::Tensor truth = SmoothFlow(2, 0, 0, h, w);
  const double diff = MaxAbsDiff(blended, truth);
  std::printf("[tiling] smooth field through 12 tiles: max|diff| %.3g px\n", diff);
  EXPECT_LE(diff, 1e-5);

  // Tiles that disagree (a different constant per tile): the blend is a convex combination and
  // changes gradually over the overlaps (steps of at most ~1/4 of the offset between two tiles,
  // where a hard seam would jump by the whole offset).
  const torch::Tensor mixed = BlendTiles(img, img, o, [&](const torch::Tensor& t1, const torch::Tensor&, const TileOrigin& t) {
    return torch::full({t1.size(0), 2, t1.size(2), t1.size(3)}, static_cast<float>((t.y / 7 + t.x / 3) % 5));
  });
  EXPECT_GE(mixed.min().item<double>(), 0.0);
  EXPECT_LE(mixed.max().item<double>(), 4.0);
  const double step_x = (mixed.slice(3, 1, w) - mixed.slice(3, 0, w - 1)).abs().max().item<double>();
  const double step_y = (mixed.slice(2, 1, h) - mixed.slice(2, 0, h - 1)).abs().max().item<double>();
  std::printf("[tiling] per-tile constants 0..4: largest neighbour step %.3g (x), %.3g (y)\n", step_x, step_y);
  EXPECT_LT(step_x, 1.0);
  EXPECT_LT(step_y, 1.0);
}

TEST(FlowFormerTiling, SmallInputsAreZeroPadded) {
  TileOptions o;
  o.tile_h = 64;
  o.tile_w = 64;
  const auto img = torch::rand({1, 3, 50, 70}) * 255;
  torch::Tensor seen;
  const torch::Tensor f = BlendTiles(img, img, o, [&](const torch::Tensor& t1, const torch::Tensor&, const TileOrigin&) {
    if (!seen.defined()) seen = t1.clone();
    return torch::ones({1, 2, 64, 64});
  });
  EXPECT_EQ(f.sizes(), (std::vector<int64_t>{1, 2, 50, 70}));
  ASSERT_TRUE(seen.defined());
  EXPECT_EQ(seen.size(2), 64);
  EXPECT_TRUE(torch::equal(seen.slice(2, 0, 50), img.slice(3, 0, 64)));
  EXPECT_EQ(seen.slice(2, 50, 64).abs().max().item<float>(), 0.0f);  // kitti432: zeros, not replicate
  EXPECT_LE((f - 1).abs().max().item<double>(), 1e-6);
}

TEST(FlowFormerTiling, OneTileEqualsUntiled) {
  torch::set_num_threads(1);
  auto net = MakeFlowNet("flowformer++");
  torch::Tensor i1, i2;
  if (testing::HaveRef()) {
    LoadWeights(*net, FfppWeights());
    i1 = RefImage("sintel_alley_128x160", 1);
    i2 = RefImage("sintel_alley_128x160", 2);
  } else {
    i1 = torch::rand({1, 3, 128, 160}) * 255;
    i2 = torch::rand({1, 3, 128, 160}) * 255;
  }
  TileOptions o;
  o.tile_h = 128;
  o.tile_w = 160;
  const FlowOutput tiled = EstimateTiled(*net, i1, i2, o);
  const FlowOutput plain = Estimate(*net, i1, i2);
  const double diff = MaxAbsDiff(tiled.flow, plain.flow);
  std::printf("[tiling] one 128x160 tile vs untiled: max|diff| %.3g px (max|flow| %.3g)\n", diff,
              plain.flow.abs().max().item<double>());
  EXPECT_LE(diff, 1e-5);
}

}  // namespace
}  // namespace fa::nets
