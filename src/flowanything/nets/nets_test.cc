// RAFT, RAFT-small and SEA-RAFT-S against the reference outputs of the official PyTorch code
// (shared/data/reference/<model>/forward_index.json), plus structure and API checks.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "flowanything/nets/checkpoint.h"
#include "flowanything/nets/layers.h"
#include "flowanything/nets/flow_estimator.h"
#include "flowanything/nets/flow_net.h"
#include "flowanything/nets/numerics.h"
#include "flowanything/nets/parallel.h"
#include "flowanything/nets/raft.h"
#include "flowanything/nets/sea_raft.h"
#include "flowanything/nets/test_support.h"

namespace fa::nets {
namespace {

using testing::DeviceTol;
using testing::DevImage;
using testing::MaxAbs;
using testing::MaxAbsDiff;
using testing::RefDir;
using testing::RefImage;
using testing::RefWeights;

nlohmann::json ForwardIndex(const std::string& model) {
  return nlohmann::json::parse(testing::ReadText(RefDir() + "/" + model + "/forward_index.json"));
}

struct KeyRow {
  std::string name;
  std::vector<int64_t> shape;
};
std::vector<KeyRow> ReadKeys(const std::string& model) {
  std::ifstream in(RefDir() + "/" + model + "/keys.tsv");
  std::vector<KeyRow> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ss(line);
    std::string name, shape;
    std::getline(ss, name, '\t');
    std::getline(ss, shape, '\t');
    KeyRow r{name, {}};
    if (shape != "scalar") {
      std::stringstream sh(shape);
      std::string d;
      while (std::getline(sh, d, 'x')) r.shape.push_back(std::stoll(d));
    }
    rows.push_back(r);
  }
  return rows;
}

// Names, shapes and order of our module's state dict == keys.tsv (minus `prefix`).
void ExpectKeysMatch(FlowNet& net, const std::string& model, const std::string& prefix) {
  const auto rows = ReadKeys(model);
  const StateDict sd = ModuleStateDict(net);
  ASSERT_EQ(sd.entries.size(), rows.size()) << model;
  for (size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(prefix + sd.entries[i].first, rows[i].name) << "entry " << i;
    EXPECT_EQ(sd.entries[i].second.sizes().vec(), rows[i].shape) << rows[i].name;
  }
}

double FlowTolerance(int iterations) { return iterations <= 4 ? 5e-5 : 1e-4; }
constexpr double kInfoTolerance = 5e-6;

void Report(const std::string& model, const std::string& entry, double diff, double tol) {
  std::printf("[ref] %-16s %-52s max|diff| %.3g (tol %.0e)\n", model.c_str(), entry.c_str(), diff, tol);
}

// Intermediates (hook recordings): loose check, printed for debugging.
void CheckIntermediate(const std::string& model, const std::string& name, const torch::Tensor& ours,
                       const std::string& file) {
  const torch::Tensor ref = testing::LoadNpy(RefDir() + "/" + model + "/" + file);
  ASSERT_TRUE(ours.defined()) << name;
  const double diff = MaxAbsDiff(ours, ref);
  const double scale = std::max(1.0, ref.abs().max().item<double>());
  const double tol = DeviceTol(1e-4 * scale, scale, testing::kGpuIntermediateRel);
  Report(model, name + " (intermediate)", diff, tol);
  EXPECT_LE(diff, tol) << name;
}

// ------------------------------------------------------------------------------------------------
// RAFT

// fast: every forward (Estimate and Forward) with fast numerics (numerics.h: Winograd
// convolutions), against the same references and tolerances; false: exact numerics throughout.
void RunRaftReference(const std::string& model, bool small, bool fast = false) {
  torch::set_num_threads(1);
  const FastNumericsScope numerics(fast);
  const int64_t winograd_before = WinogradForwardCount(), products_before = OnednnMatmulCount();
  RaftConfig cfg;
  cfg.small = small;
  auto net = std::make_shared<Raft>(cfg);
  ExpectKeysMatch(*net, model, "module.");
  LoadWeights(*net, RefWeights(model + ".pth"));
  net->to(testing::TestDevice());
  net->eval();
  torch::NoGradGuard no_grad;

  const auto index = ForwardIndex(model);
  std::map<std::string, FlowOutput> runs;  // "<input>/<fn>/<iters>" -> output
  ForwardTrace trace;
  auto run = [&](const std::string& input, const std::string& fn, int iters) -> const FlowOutput& {
    const std::string key = input + "/" + fn + "/" + std::to_string(iters);
    auto it = runs.find(key);
    if (it != runs.end()) return it->second;
    const auto i1 = DevImage(input, 1), i2 = DevImage(input, 2);
    FlowOutput out;
    if (fn == "raft_padded") {
      EstimateOptions eo;
      eo.iters = iters;
      eo.all_predictions = true;  // the recipes index the iterations
      eo.exact = !fast;
      out = Estimate(*net, i1, i2, eo);
    } else {
      ForwardOptions fo;
      fo.iters = iters;
      if (input == "sintel_alley_128x160" && iters == 12) fo.trace = &trace;
      out = net->Forward(i1, i2, fo);
    }
    return runs.emplace(key, out).first->second;
  };

  int checked = 0;
  for (const auto& e : index["entries"]) {
    if (e["recipe"].is_null()) continue;
    const auto& r = e["recipe"];
    const std::string fn = r["fn"];
    const int iters = r["iters"];
    const FlowOutput& out = run(e["input"], fn, iters);
    torch::Tensor ours;
    int n_iter = iters;
    if (r.contains("index")) {
      const int k = r["index"];
      ASSERT_LT(k, static_cast<int>(out.flow_predictions.size()));
      ours = out.flow_predictions[k];
      n_iter = k + 1;
    } else if (r["output"] == "flow_low") {
      ours = out.flow_low;
    } else {
      ours = out.flow;  // flow_up / unpadded flow
    }
    const torch::Tensor ref = testing::LoadNpy(RefDir() + "/" + model + "/" + e["file"].get<std::string>());
    ASSERT_EQ(ours.sizes(), ref.sizes()) << e["name"];
    const double diff = MaxAbsDiff(ours, ref);
    const double tol = DeviceTol(FlowTolerance(n_iter), MaxAbs(ref));
    Report(model, e["name"], diff, tol);
    EXPECT_LE(diff, tol) << e["name"];
    ++checked;
  }
  EXPECT_GE(checked, 20);

  // Intermediates of the traced 12-iteration sintel run.
  run("sintel_alley_128x160", "raft", 12);
  const std::string dir = "forward/sintel_alley_128x160/";
  CheckIntermediate(model, "fnet_fmap1", trace.fnet_fmap1, dir + "fnet_fmap1.npy");
  CheckIntermediate(model, "cnet_out", trace.cnet_out, dir + "cnet_out.npy");
  CheckIntermediate(model, "corr_itr01", trace.corr.at(1), dir + "corr_itr01.npy");
  for (int k : {0, 3, 11}) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "iters12_delta_flow_itr%02d", k);
    CheckIntermediate(model, buf, trace.delta_flow.at(k), dir + buf + ".npy");
    std::snprintf(buf, sizeof buf, "iters12_flow_low_itr%02d", k);
    CheckIntermediate(model, buf, trace.flow_low.at(k), dir + buf + ".npy");
  }
  EXPECT_EQ(WinogradForwardCount() > winograd_before, fast && WinogradAvailable()) << "the Winograd path was (not) taken";
  EXPECT_EQ(OnednnMatmulCount() > products_before, fast && OnednnAvailable()) << "oneDNN's products were (not) taken";
}

TEST(RaftReference, Small) {
  FA_REQUIRE_REF();
  RunRaftReference("raft_small_seed0", true);
}

TEST(RaftReference, Full) {
  FA_REQUIRE_REF();
  RunRaftReference("raft_full_seed0", false);
}

TEST(RaftReference, SmallFastNumerics) {
  FA_REQUIRE_REF();
  RunRaftReference("raft_small_seed0", true, true);
}

TEST(RaftReference, FullFastNumerics) {
  FA_REQUIRE_REF();
  RunRaftReference("raft_full_seed0", false, true);
}

// ------------------------------------------------------------------------------------------------
// SEA-RAFT

void RunSeaRaftReference(const std::string& weights_file, bool fast = false) {
  torch::set_num_threads(1);
  const FastNumericsScope numerics(fast);
  const int64_t winograd_before = WinogradForwardCount(), products_before = OnednnMatmulCount();
  const std::string model = "sea_raft_S_seed0";
  auto net = std::make_shared<SeaRaft>(SeaRaftConfig::Preset("S"));
  ExpectKeysMatch(*net, model, "");
  LoadWeights(*net, RefWeights(weights_file));
  net->to(testing::TestDevice());
  net->eval();
  torch::NoGradGuard no_grad;

  const auto index = ForwardIndex(model);
  std::map<std::string, FlowOutput> runs;
  ForwardTrace trace;
  auto run = [&](const std::string& input, const std::string& fn, int iters) -> const FlowOutput& {
    const std::string key = input + "/" + fn + "/" + std::to_string(iters);
    auto it = runs.find(key);
    if (it != runs.end()) return it->second;
    const auto i1 = DevImage(input, 1), i2 = DevImage(input, 2);
    FlowOutput out;
    if (fn == "sea_calc_flow") {
      EstimateOptions eo;  // spring-S: scale -1, iters 4
      eo.exact = !fast;
      out = Estimate(*net, i1, i2, eo);
    } else {
      ForwardOptions fo;
      fo.iters = iters;
      if (input == "sintel_alley_128x160" && iters == 4) fo.trace = &trace;
      out = net->Forward(i1, i2, fo);
    }
    return runs.emplace(key, out).first->second;
  };

  int checked = 0;
  for (const auto& e : index["entries"]) {
    if (e["recipe"].is_null()) continue;
    const auto& r = e["recipe"];
    const std::string fn = r["fn"];
    const int iters = r.contains("iters") ? r["iters"].get<int>() : net->DefaultIters();
    const FlowOutput& out = run(e["input"], fn, iters);
    const std::string output = r["output"];
    torch::Tensor ours;
    int n_iter = iters;
    bool is_info = false;
    if (output == "final" || fn == "sea_calc_flow") {
      ours = out.flow;
    } else {
      const int k = r["index"];
      const auto& list = output == "info" ? out.info_predictions : out.flow_predictions;
      ASSERT_EQ(static_cast<int>(list.size()), iters + 1);
      ours = k < 0 ? list.back() : list.at(k);
      if (k >= 0) n_iter = k;
      is_info = output == "info";
    }
    const torch::Tensor ref = testing::LoadNpy(RefDir() + "/" + model + "/" + e["file"].get<std::string>());
    ASSERT_EQ(ours.sizes(), ref.sizes()) << e["name"];
    const double diff = MaxAbsDiff(ours, ref);
    const double tol = DeviceTol(is_info ? kInfoTolerance : FlowTolerance(n_iter), MaxAbs(ref));
    Report(model + (weights_file.find("safetensors") != std::string::npos ? "/st" : "/pth"), e["name"], diff, tol);
    EXPECT_LE(diff, tol) << e["name"];
    ++checked;
  }
  EXPECT_GE(checked, 15);

  run("sintel_alley_128x160", "sea", 4);
  const std::string dir = "forward/sintel_alley_128x160/";
  CheckIntermediate(model, "cnet_out", trace.cnet_out, dir + "cnet_out.npy");
  CheckIntermediate(model, "fnet_fmap1", trace.fnet_fmap1, dir + "fnet_fmap1.npy");
  CheckIntermediate(model, "corr_itr00", trace.corr.at(0), dir + "corr_itr00.npy");
  for (int k = 0; k <= 4; ++k) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "iters4_flow8x_itr%02d", k);
    CheckIntermediate(model, buf, trace.flow8x.at(k), dir + buf + ".npy");
    std::snprintf(buf, sizeof buf, "iters4_flow_head_itr%02d", k);
    CheckIntermediate(model, buf, trace.flow_head.at(k), dir + buf + ".npy");
  }
  EXPECT_EQ(WinogradForwardCount() > winograd_before, fast && WinogradAvailable()) << "the Winograd path was (not) taken";
  EXPECT_EQ(OnednnMatmulCount() > products_before, fast && OnednnAvailable()) << "oneDNN's products were (not) taken";
}

TEST(SeaRaftReference, SFromPth) {
  FA_REQUIRE_REF();
  RunSeaRaftReference("sea_raft_S_seed0.pth");
}

TEST(SeaRaftReference, SFromSafetensors) {
  FA_REQUIRE_REF();
  RunSeaRaftReference("sea_raft_S_seed0.safetensors");
}

TEST(SeaRaftReference, SFastNumerics) {
  FA_REQUIRE_REF();
  RunSeaRaftReference("sea_raft_S_seed0.pth", true);
}

// ------------------------------------------------------------------------------------------------
// On-demand correlation == all-pairs

void ExpectOnDemandMatches(FlowNet& net, const std::string& model) {
  torch::set_num_threads(1);
  net.to(testing::TestDevice());
  net.eval();
  torch::NoGradGuard no_grad;
  const auto i1 = DevImage("sintel_alley_128x160", 1), i2 = DevImage("sintel_alley_128x160", 2);
  ForwardTrace ta, tb;
  ForwardOptions a, b;
  a.trace = &ta;
  b.trace = &tb;
  b.corr = CorrImpl::kOnDemand;
  const FlowOutput oa = net.Forward(i1, i2, a);
  const FlowOutput ob = net.Forward(i1, i2, b);
  // The first lookup sees identical inputs: the correlation features themselves agree up to float
  // rounding (different summation order and bilinear-weight arithmetic; the features reach
  // |corr| ~ 100-200, so compare relative to their magnitude).
  const double corr_diff = MaxAbsDiff(ta.corr.at(0), tb.corr.at(0));
  const double corr_max = MaxAbs(ta.corr.at(0));
  double flow_diff = 0, flow_max = 0;
  for (size_t i = 0; i < oa.flow_predictions.size(); ++i) {
    flow_diff = std::max(flow_diff, MaxAbsDiff(oa.flow_predictions[i], ob.flow_predictions[i]));
    flow_max = std::max(flow_max, MaxAbs(oa.flow_predictions[i]));
  }
  // On a GPU both paths run there, in other kernels (cuBLAS volume + grid_sample against gathered
  // dot products): 1e-5 relative for the features, the GPU flow bound for the flows.
  const double corr_tol = DeviceTol(2e-6 * corr_max, corr_max, 1e-5);
  std::printf("[on-demand] %-16s corr(first lookup) max|diff| %.3g (max|corr| %.3g, rel %.2g); "
              "flow, all %zu predictions: max|diff| %.3g px\n",
              model.c_str(), corr_diff, corr_max, corr_diff / corr_max, oa.flow_predictions.size(), flow_diff);
  EXPECT_LE(corr_diff, corr_tol);
  // Within the implementation variation the official code itself shows (README: up to 4.4e-5 px
  // for RAFT-small with oneDNN off, 2.3e-5 with 2 threads).
  EXPECT_LE(flow_diff, DeviceTol(5e-5, flow_max));
  // With autograd on, the on-demand lookup takes its differentiable (gather) path instead.
  torch::Tensor grad_corr;
  {
    torch::AutoGradMode grad(true);
    ForwardTrace tc;
    ForwardOptions c = b;
    c.trace = &tc;
    c.iters = 1;
    net.Forward(i1, i2, c);
    ASSERT_TRUE(tc.corr.at(0).requires_grad());
    grad_corr = tc.corr.at(0).detach();
  }
  const double path_diff = MaxAbsDiff(grad_corr, tb.corr.at(0));
  std::printf("[on-demand] %-16s differentiable vs direct lookup: max|diff| %.3g\n", model.c_str(), path_diff);
  EXPECT_LE(path_diff, corr_tol);
}

TEST(OnDemandCorr, MatchesAllPairsRaft) {
  FA_REQUIRE_REF();
  auto net = MakeFlowNet("raft");
  LoadWeights(*net, RefWeights("raft_full_seed0.pth"));
  ExpectOnDemandMatches(*net, "raft_full_seed0");
}

TEST(OnDemandCorr, MatchesAllPairsRaftSmall) {
  FA_REQUIRE_REF();
  auto net = MakeFlowNet("raft-small");
  LoadWeights(*net, RefWeights("raft_small_seed0.pth"));
  ExpectOnDemandMatches(*net, "raft_small_seed0");
}

TEST(OnDemandCorr, MatchesAllPairsSeaRaft) {
  FA_REQUIRE_REF();
  auto net = MakeFlowNet("sea-raft-s");
  LoadWeights(*net, RefWeights("sea_raft_S_seed0.pth"));
  ExpectOnDemandMatches(*net, "sea_raft_S_seed0");
}

// ------------------------------------------------------------------------------------------------
// Structure, presets, API

TEST(Structure, ParameterCountsAndPresets) {
  // Official counts (TRAINING.md / config.json): RAFT 5,257,536; RAFT-small 990,162;
  // SEA-RAFT S 8,883,460; M and L 19,663,876 with 472 state-dict entries.
  EXPECT_EQ(MakeFlowNet("raft")->ParameterCount(), 5257536);
  EXPECT_EQ(MakeFlowNet("raft-small")->ParameterCount(), 990162);
  auto s = MakeFlowNet("sea-raft-s");
  EXPECT_EQ(s->ParameterCount(), 8883460);
  EXPECT_EQ(ModuleStateDict(*s).entries.size(), 276u);
  for (const char* name : {"sea-raft-m", "sea-raft-l"}) {
    auto net = MakeFlowNet(name);
    EXPECT_EQ(net->ParameterCount(), 19663876) << name;
    EXPECT_EQ(ModuleStateDict(*net).entries.size(), 472u) << name;
  }
  EXPECT_EQ(MakeFlowNet("sea-raft-l")->DefaultIters(), 12);
  EXPECT_EQ(MakeFlowNet("sea-raft-m")->DefaultIters(), 4);
  EXPECT_EQ(MakeFlowNet("sea-raft-s")->EvalScale(), -1);
  EXPECT_THROW(MakeFlowNet("flownet2"), std::invalid_argument);
}

TEST(Structure, AliasedBatchNormSharesTensors) {
  auto net = MakeFlowNet("raft");
  const StateDict sd = ModuleStateDict(*net);
  const torch::Tensor* a = sd.Find("cnet.layer2.0.norm3.weight");
  const torch::Tensor* b = sd.Find("cnet.layer2.0.downsample.1.weight");
  ASSERT_TRUE(a && b);
  EXPECT_TRUE(a->is_same(*b));
  // UniqueParameters drops the alias duplicates that named_parameters() lists.
  EXPECT_LT(net->UniqueParameters().size(), net->parameters().size());
}

TEST(Structure, ConfigFromJson) {
  const auto c = SeaRaftConfig::FromJsonString(
      R"({"name": "sintel-M", "pretrain": "resnet34", "initial_dim": 64, "block_dims": [64, 128, 256],
          "radius": 4, "dim": 128, "num_blocks": 2, "iters": 4, "scale": 0, "use_var": true,
          "var_min": 0, "var_max": 10, "gpus": [0, 1]})");
  EXPECT_EQ(c.pretrain, "resnet34");
  EXPECT_EQ(c.scale, 0);
  EXPECT_EQ(c.Blocks(), (std::vector<int>{3, 4, 6}));
  EXPECT_THROW(SeaRaftConfig::FromJsonString(R"({"pretrain": "resnet50"})"), std::invalid_argument);
  EXPECT_THROW(SeaRaftConfig::FromJsonString("{not json"), std::invalid_argument);
}

// Devices by name: cpu always; auto falls back to the CPU without CUDA; CUDA on a build or machine
// without it, and names that are no device, are one clear error.
TEST(Api, ResolveDevice) {
  EXPECT_EQ(ResolveDevice("cpu"), torch::Device(torch::kCPU));
  for (const char* bad : {"gpu", "cuda:", "cuda:x", "CPU", ""}) {
    try {
      ResolveDevice(bad);
      ADD_FAILURE() << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("is not cpu, cuda, cuda:N or auto"), std::string::npos) << e.what();
    }
  }
  if (!at::hasCUDA()) {
    EXPECT_EQ(ResolveDevice("auto"), torch::Device(torch::kCPU));
    for (const char* cuda : {"cuda", "cuda:1"}) {
      try {
        ResolveDevice(cuda);
        ADD_FAILURE() << cuda << " accepted without CUDA";
      } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("no CUDA: this LibTorch build has none"), std::string::npos) << e.what();
      }
    }
  } else {
    EXPECT_THROW(ResolveDevice("cuda:" + std::to_string(torch::cuda::device_count())), std::invalid_argument);
  }
}

// The fused inference lookup (all levels in one pass) against grid_sample per level, the path
// autograd takes and the official bilinear_sampler: bit for bit, for both pyramids, with windows
// reaching outside the map and positions at integers, halves and anywhere.
TEST(AllPairsCorr, FusedLookupIsGridSampleBitForBit) {
  torch::manual_seed(5);
  for (const auto pyramid : {CorrPyramid::kPoolVolume, CorrPyramid::kDownsampleFmap2}) {
    for (const auto& hw : std::vector<std::pair<int64_t, int64_t>>{{16, 20}, {23, 37}}) {
      const int64_t h = hw.first, w = hw.second;
      const auto f1 = torch::randn({2, 256, h, w}), f2 = torch::randn({2, 256, h, w});
      auto coords = CoordsGrid(2, h, w, f1.options()) + torch::randn({2, 2, h, w}) * 6;
      coords.index_put_({0, torch::indexing::Slice(), 0, torch::indexing::Slice()}, 3.5);  // halves
      coords.index_put_({1, 0, 1}, -7.0);  // windows wholly outside
      const CorrBlock fused(f1, f2, 4, 4, pyramid, CorrImpl::kAllPairs);
      // grid_sample per level: coords that carry a gradient take the official path.
      const CorrBlock sampled(f1, f2, 4, 4, pyramid, CorrImpl::kAllPairs);
      const auto a = fused(coords);
      const auto b = sampled(coords.clone().requires_grad_(true)).detach();
      ASSERT_EQ(a.sizes(), b.sizes());
      EXPECT_TRUE(torch::equal(a, b)) << "max |diff| " << (a - b).abs().max().item<double>() << " at " << h << "x" << w;
      const int threads = torch::get_num_threads();
      torch::set_num_threads(3 - std::min(threads, 2));  // the other of 1 and 2
      EXPECT_TRUE(torch::equal(fused(coords), a)) << "thread count changed the lookup at " << h << "x" << w;
      torch::set_num_threads(threads);
    }
  }
}

// The lookups' loops (at::parallel_for in this library) run on the threads torch is set to: a
// build without OpenMP in fa_nets ran them on one thread, whatever the setting.
TEST(Parallel, LibraryLoopsUseTheThreadsTorchIsSetTo) {
  const int threads = torch::get_num_threads();
  for (const int th : {1, 2, 3}) {
    torch::set_num_threads(th);
    EXPECT_EQ(ParallelForThreads(64), th);
    EXPECT_EQ(ParallelForThreads(2), std::min(th, 2));
  }
  torch::set_num_threads(threads);
}

// In training the fused lookup carries the volumes' gradient itself (summed in place over the
// lookups): the gradients that reach fmap1 and fmap2 through several lookups, one of them unused,
// are grid_sample's (per level, autograd's sums) up to float rounding, at 1 and 2 threads and
// over repeated backward passes of one graph.
TEST(AllPairsCorr, FusedLookupGradientIsGridSamples) {
  torch::manual_seed(6);
  const int threads = torch::get_num_threads();
  for (const auto pyramid : {CorrPyramid::kPoolVolume, CorrPyramid::kDownsampleFmap2}) {
    const int64_t h = 19, w = 26;
    const auto f1 = torch::randn({2, 64, h, w}), f2 = torch::randn({2, 64, h, w});
    std::vector<torch::Tensor> coords, weights;
    for (int i = 0; i < 3; ++i) {
      auto c = CoordsGrid(2, h, w, f1.options()) + torch::randn({2, 2, h, w}) * 5;
      if (i == 1) c.index_put_({1, 0, 2}, -9.0);  // windows wholly outside
      coords.push_back(c);
      weights.push_back(torch::randn({2, 4 * 81, h, w}));
    }
    // The second lookup's output is unused: no gradient comes back through it.
    const auto grads = [&](bool reference, int th, int passes = 1) {
      torch::set_num_threads(th);
      const auto a = f1.clone().requires_grad_(true), b = f2.clone().requires_grad_(true);
      const CorrBlock corr(a, b, 4, 4, pyramid, CorrImpl::kAllPairs);
      torch::Tensor loss = torch::zeros({});
      for (int i = 0; i < 3; ++i) {
        const auto out = corr(reference ? coords[i].clone().requires_grad_(true) : coords[i]);
        if (i != 1) loss = loss + (out * weights[i]).sum();
      }
      for (int pass = 0; pass < passes; ++pass) loss.backward({}, /*retain_graph=*/pass + 1 < passes);
      return std::make_pair(a.grad() / passes, b.grad() / passes);
    };
    const auto ref = grads(true, 1);
    // 2 threads, and three backward passes over the retained graph (each must bring its own sum).
    for (const auto& fused : {grads(false, 1), grads(false, 2), grads(false, 1, 3)}) {
      for (const auto& [mine, theirs] : {std::make_pair(fused.first, ref.first), std::make_pair(fused.second, ref.second)}) {
        const double scale = theirs.abs().max().item<double>();
        ASSERT_GT(scale, 0);
        EXPECT_LE((mine - theirs).abs().max().item<double>(), 1e-5 * scale) << static_cast<int>(pyramid);
      }
    }
  }
  torch::set_num_threads(threads);
}

// Inference computes only the final prediction (no mask heads, no upsampling of the others): the
// final flow is bit for bit the one of a pass that keeps every prediction.
TEST(Api, EstimateFinalOnlyIsTheLastOfAllPredictions) {
  torch::set_num_threads(1);
  torch::manual_seed(3);
  const auto a = torch::rand({1, 3, 128, 136}) * 255, b = torch::rand({1, 3, 128, 136}) * 255;
  for (const char* model : {"raft", "raft-small", "sea-raft-s"}) {
    auto net = MakeFlowNet(model);
    EstimateOptions eo;
    eo.scale = 0;
    const FlowOutput last = Estimate(*net, a, b, eo);
    eo.all_predictions = true;
    const FlowOutput every = Estimate(*net, a, b, eo);
    const size_t n = static_cast<size_t>(net->DefaultIters()) + (std::string(model) == "sea-raft-s" ? 1 : 0);
    ASSERT_EQ(every.flow_predictions.size(), n) << model;
    ASSERT_EQ(last.flow_predictions.size(), 1u) << model;
    EXPECT_TRUE(torch::equal(last.flow, every.flow)) << model;
    EXPECT_TRUE(torch::equal(last.flow_low, every.flow_low)) << model;
    if (every.info.defined()) {
      EXPECT_TRUE(torch::equal(last.info, every.info)) << model;
    }
  }
}

TEST(Api, RejectsInputsUnder128Px) {
  auto raft = MakeFlowNet("raft-small");
  auto sea = MakeFlowNet("sea-raft-s");
  const auto a = torch::rand({1, 3, 96, 128}) * 255;
  EXPECT_THROW(Estimate(*raft, a, a), std::invalid_argument);
  EstimateOptions eo;
  eo.scale = 0;
  EXPECT_THROW(Estimate(*sea, a, a, eo), std::invalid_argument);
  // SEA-RAFT's spring presets halve the input: 200x200 runs at 100x100.
  const auto b = torch::rand({1, 3, 200, 200}) * 255;
  EXPECT_THROW(Estimate(*sea, b, b), std::invalid_argument);
  // RAFT's raw Forward wants multiples of 8.
  const auto c = torch::rand({1, 3, 131, 165}) * 255;
  EXPECT_THROW(raft->Forward(c, c), std::invalid_argument);
}

// The torch-free wrapper on 8-bit RGB buffers: same numbers as the reference (131x165: padding).
TEST(Api, FlowEstimatorOnRgbBuffers) {
  FA_REQUIRE_REF();
  const std::string input = "rubberwhale_131x165";
  const auto a = fixtures::ReadRgb8(RefDir() + "/inputs/" + input + "_img1.png");
  const auto b = fixtures::ReadRgb8(RefDir() + "/inputs/" + input + "_img2.png");
  const RgbImage im1{a.data.data(), a.width, a.height, static_cast<size_t>(a.width) * 3};
  const RgbImage im2{b.data.data(), b.width, b.height, static_cast<size_t>(b.width) * 3};
  struct Case {
    std::string model, weights, ref_flow, ref_info;
    int iters;
  };
  const Case cases[] = {
      {"raft-small", "raft_small_seed0.pth", "raft_small_seed0/forward/" + input + "/padded_sintel_iters12_flow_unpadded.npy",
       "", 12},
      {"sea-raft-s", "sea_raft_S_seed0.safetensors", "sea_raft_S_seed0/forward/" + input + "/iters4_final_flow.npy",
       "sea_raft_S_seed0/forward/" + input + "/iters4_final_info.npy", 4},
  };
  for (const auto& cs : cases) {
    EstimatorOptions o;
    o.model = cs.model;
    o.weights = RefWeights(cs.weights);
    o.iters = cs.iters;
    o.threads = 1;
    o.scale = 0;
    o.device = testing::TestDeviceName();
    const FlowEstimator est(o);
    const FlowField f = est.Estimate(im1, im2);
    ASSERT_EQ(f.width, 165);
    ASSERT_EQ(f.height, 131);
    const auto ref = testing::LoadNpy(RefDir() + "/" + cs.ref_flow);  // (1, 2, H, W)
    const auto ours = torch::from_blob(const_cast<float*>(f.flow.data()), {131, 165, 2}).permute({2, 0, 1}).unsqueeze(0);
    EXPECT_LE(MaxAbsDiff(ours, ref), DeviceTol(1e-4, MaxAbs(ref))) << cs.model;
    if (!cs.ref_info.empty()) {
      ASSERT_EQ(f.info.size(), 131u * 165u * 4u);
      const auto ri = testing::LoadNpy(RefDir() + "/" + cs.ref_info);
      const auto oi = torch::from_blob(const_cast<float*>(f.info.data()), {131, 165, 4}).permute({2, 0, 1}).unsqueeze(0);
      EXPECT_LE(MaxAbsDiff(oi, ri), DeviceTol(kInfoTolerance, MaxAbs(ri))) << cs.model;
    } else {
      EXPECT_TRUE(f.info.empty());
    }
  }
}

TEST(Api, TrainModeForwardBackwardAndFreezeBn) {
  torch::set_num_threads(2);
  for (const char* name : {"raft", "sea-raft-s"}) {
    auto net = MakeFlowNet(name);
    net->train();
    net->FreezeBn();
    const auto i1 = torch::rand({1, 3, 128, 128}) * 255, i2 = torch::rand({1, 3, 128, 128}) * 255;
    ForwardOptions fo;
    fo.iters = 2;
    fo.corr = std::string(name) == "raft" ? CorrImpl::kAllPairs : CorrImpl::kOnDemand;
    const FlowOutput out = net->Forward(i1, i2, fo);
    torch::Tensor loss = torch::zeros({});
    for (const auto& f : out.flow_predictions) loss = loss + f.abs().mean();
    loss.backward();
    int with_grad = 0;
    for (const auto& p : net->UniqueParameters()) with_grad += p.grad().defined();
    EXPECT_GT(with_grad, 0) << name;
  }
}

// ------------------------------------------------------------------------------------------------
// Train-mode forward: the step-0 losses of the official one-step training references
// (batch = sintel_alley_128x160 + rubberwhale_128x160, fp32, no augmentation).

double JsonLoss(const std::string& file) {
  return nlohmann::json::parse(testing::ReadText(RefDir() + "/" + file))["loss_step0"].get<double>();
}

// RAFT sequence_loss: sum_i gamma^(n-1-i) * mean over (N,2,H,W) of mask * |pred_i - gt|.
void ExpectRaftTrainLoss(const std::string& model, bool small, bool freeze_bn, const std::string& json) {
  torch::set_num_threads(1);
  RaftConfig cfg;
  cfg.small = small;
  auto net = std::make_shared<Raft>(cfg);
  LoadWeights(*net, RefWeights(model + ".pth"));
  net->to(testing::TestDevice());
  net->train();
  if (freeze_bn) net->FreezeBn();
  const testing::TrainBatch b = testing::ReferenceTrainBatch().To(testing::TestDevice());
  ForwardOptions fo;
  fo.iters = 12;
  const FlowOutput out = net->Forward(b.image1, b.image2, fo);
  const auto mag = torch::sum(b.flow * b.flow, 1).sqrt();
  const auto mask = ((b.valid >= 0.5) & (mag < 400)).unsqueeze(1);
  torch::Tensor loss = torch::zeros({});
  const int n = static_cast<int>(out.flow_predictions.size());
  for (int i = 0; i < n; ++i) {
    loss = loss + std::pow(0.8, n - i - 1) * (mask * (out.flow_predictions[i] - b.flow).abs()).mean();
  }
  const double ref = JsonLoss(model + "/" + json);
  const double rel = std::abs(loss.item<double>() - ref) / ref;
  std::printf("[train] %-16s %-24s loss_step0 %.9g vs %.9g (rel %.2g)\n", model.c_str(), json.c_str(),
              loss.item<double>(), ref, rel);
  EXPECT_LE(rel, DeviceTol(1e-5));
}

TEST(TrainReference, RaftSmallChairsLoss) {
  FA_REQUIRE_REF();
  ExpectRaftTrainLoss("raft_small_seed0", true, false, "train_step_chairs.json");
}
TEST(TrainReference, RaftChairsLossTrainModeBn) {
  FA_REQUIRE_REF();
  ExpectRaftTrainLoss("raft_full_seed0", false, false, "train_step_chairs.json");
}
TEST(TrainReference, RaftThingsLossFrozenBn) {
  FA_REQUIRE_REF();
  ExpectRaftTrainLoss("raft_full_seed0", false, true, "train_step_things.json");
}

// SEA-RAFT sequence_loss over iters+1 predictions of the mixture-of-Laplace NLL, averaged over
// the valid finite entries; BN in train mode (fnet called per image).
TEST(TrainReference, SeaRaftSLoss) {
  FA_REQUIRE_REF();
  torch::set_num_threads(1);
  auto net = std::make_shared<SeaRaft>(SeaRaftConfig::Preset("S"));
  LoadWeights(*net, RefWeights("sea_raft_S_seed0.pth"));
  net->to(testing::TestDevice());
  net->train();
  const testing::TrainBatch b = testing::ReferenceTrainBatch().To(testing::TestDevice());
  const FlowOutput out = net->Forward(b.image1, b.image2);
  const auto mag = torch::sum(b.flow * b.flow, 1).sqrt();
  const auto valid = ((b.valid >= 0.5) & (mag < 400)).unsqueeze(1);
  torch::Tensor loss = torch::zeros({});
  const int n = static_cast<int>(out.flow_predictions.size());
  ASSERT_EQ(n, 5);
  for (int i = 0; i < n; ++i) {
    const auto nll = SeaRaftMixtureNll(out.flow_predictions[i], out.info_predictions[i], b.flow, net->config());
    const auto mask = (~torch::isnan(nll.detach())) & (~torch::isinf(nll.detach())) & valid;
    loss = loss + std::pow(0.85, n - i - 1) * ((mask * nll).sum() / mask.sum());
  }
  const double ref = JsonLoss("sea_raft_S_seed0/train_step.json");
  const double rel = std::abs(loss.item<double>() - ref) / ref;
  std::printf("[train] %-16s %-24s loss_step0 %.9g vs %.9g (rel %.2g)\n", "sea_raft_S_seed0", "train_step.json",
              loss.item<double>(), ref, rel);
  EXPECT_LE(rel, DeviceTol(1e-5));
}

}  // namespace
}  // namespace fa::nets
