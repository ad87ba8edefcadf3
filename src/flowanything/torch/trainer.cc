// `flowanything train`: the training loop of the official RAFT / SEA-RAFT trainers in C++ (the
// plugin side; options, data and augmentation are torch-free in train/). One step: batch from the
// loader threads -> forward in train mode -> sequence loss -> backward -> (data-parallel: one
// allreduce of the gradients and the step's figures) -> clip -> AdamW at the OneCycle rate.
// Checkpoints hold everything a resume needs; only rank 0 writes files.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <thread>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/estimation/benchmarks.h"
#include "flowanything/eval/metrics.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/image_io.h"
#include "flowanything/models/torch_plugin.h"
#include "flowanything/nets/checkpoint.h"
#include "flowanything/nets/flow_net.h"
#include "flowanything/nets/raft.h"
#include "flowanything/nets/training.h"
#include "flowanything/torch/distributed.h"
#include "flowanything/train/train_callbacks.h"
#include "flowanything/train/data_spec.h"
#include "flowanything/train/train_options.h"
#include "flowanything/train/training_data.h"
#include "flowanything/util/dir_lock.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

namespace fs = std::filesystem;
using train::TrainOptions;

constexpr int kCheckpointFormat = 1;

// ---- tensors from samples --------------------------------------------------------------------

torch::Tensor ImageTensor(const cv::Mat3b& rgb) {
  cv::Mat3b c = rgb.isContinuous() ? rgb : rgb.clone();
  return torch::from_blob(c.data, {c.rows, c.cols, 3}, torch::kUInt8).permute({2, 0, 1}).to(torch::kFloat).clone();
}
torch::Tensor FlowTensor(const cv::Mat2f& flow) {
  cv::Mat2f c = flow.isContinuous() ? flow : flow.clone();
  return torch::from_blob(c.data, {c.rows, c.cols, 2}, torch::kFloat).permute({2, 0, 1}).clone();
}
torch::Tensor ValidTensor(const cv::Mat1f& valid) {
  cv::Mat1f c = valid.isContinuous() ? valid : valid.clone();
  return torch::from_blob(c.data, {c.rows, c.cols}, torch::kFloat).clone();
}

struct BatchTensors {
  torch::Tensor image1, image2, flow, valid;
};
BatchTensors ToTensors(const train::Batch& b) {
  std::vector<torch::Tensor> i1, i2, fl, va;
  for (const auto& s : b.samples) {
    i1.push_back(ImageTensor(s.img1));
    i2.push_back(ImageTensor(s.img2));
    fl.push_back(FlowTensor(s.flow));
    va.push_back(ValidTensor(s.valid));
  }
  return {torch::stack(i1), torch::stack(i2), torch::stack(fl), torch::stack(va)};
}

torch::Tensor BgrToRgbTensor(const cv::Mat3b& bgr) {
  return ImageTensor(bgr).flip({0});  // channel order BGR -> RGB
}

// ---- checkpoints -------------------------------------------------------------------------------

std::string StepName(int64_t step) {
  char b[40];
  std::snprintf(b, sizeof b, "step_%08" PRId64, step);
  return b;
}

struct CheckpointRef {
  int64_t step = 0;
  fs::path dir;
};

// Complete checkpoints (state.json written last, in a folder renamed into place), oldest first.
std::vector<CheckpointRef> ListCheckpoints(const fs::path& dir) {
  std::vector<CheckpointRef> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("step_", 0) != 0 || name.find('.') != std::string::npos) continue;
    if (!fs::exists(e.path() / "state.json", ec)) continue;
    try {
      out.push_back({std::stoll(name.substr(5)), e.path()});
    } catch (...) {
    }
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.step < b.step; });
  return out;
}

std::vector<std::string> UniqueParameterNames(const nets::FlowNet& net) {
  std::vector<std::string> names;
  std::set<const void*> seen;
  for (const auto& item : net.named_parameters())
    if (seen.insert(item.value().unsafeGetTensorImpl()).second) names.push_back(item.key());
  return names;
}

void WriteCheckpoint(const fs::path& dir, int64_t step, nets::FlowNet& net, const nets::AdamW& opt,
                     const nlohmann::json& state) {
  const fs::path final_dir = dir / StepName(step);
  const fs::path tmp = dir / (StepName(step) + ".partial");
  std::error_code ec;
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (ec) throw FileError(tmp.string(), "cannot create the checkpoint folder (" + ec.message() + ")");
  try {
    nets::SaveWeights(net, (tmp / "weights.pth").string());
    nets::StateDict sd;
    const std::vector<std::string> names = UniqueParameterNames(net);
    for (size_t i = 0; i < names.size(); ++i) {
      const auto& s = opt.state()[i];
      if (!s.exp_avg.defined()) continue;
      sd.entries.push_back({"exp_avg." + names[i], s.exp_avg});
      sd.entries.push_back({"exp_avg_sq." + names[i], s.exp_avg_sq});
      sd.entries.push_back({"step." + names[i], torch::tensor(s.step, torch::kLong)});
    }
    nets::WritePth(sd, (tmp / "optimizer.pth").string());
    const std::string text = state.dump(2) + "\n";
    WriteFileBytes((tmp / "state.json").string(), text.data(), text.size());
  } catch (const std::exception& ex) {
    fs::remove_all(tmp, ec);
    throw Error("writing checkpoint " + final_dir.string() + ": " + FirstLine(ex.what()));
  }
  fs::remove_all(final_dir, ec);
  fs::rename(tmp, final_dir, ec);
  if (ec) throw FileError(final_dir.string(), "cannot rename the checkpoint into place (" + ec.message() + ")");
}

// Loads weights and optimizer state of a checkpoint; returns its state.json.
nlohmann::json ReadCheckpoint(const CheckpointRef& c, nets::FlowNet& net, nets::AdamW& opt) {
  const std::string state_path = (c.dir / "state.json").string();
  nlohmann::json state;
  try {
    const auto bytes = ReadFileBytes(state_path, 1 << 20);
    state = nlohmann::json::parse(bytes.begin(), bytes.end());
  } catch (const nlohmann::json::exception& ex) {
    throw FileError(state_path, std::string("is not valid JSON: ") + ex.what());
  }
  if (!state.is_object() || state.value("format", 0) != kCheckpointFormat || !state.contains("step"))
    throw FileError(state_path, "is not a checkpoint state of this version");
  try {
    nets::LoadWeights(net, (c.dir / "weights.pth").string());
    const nets::StateDict sd = nets::ReadPth((c.dir / "optimizer.pth").string());
    const std::vector<std::string> names = UniqueParameterNames(net);
    std::vector<nets::AdamW::ParamState> st(names.size());
    for (size_t i = 0; i < names.size(); ++i) {
      const torch::Tensor* m = sd.Find("exp_avg." + names[i]);
      const torch::Tensor* v = sd.Find("exp_avg_sq." + names[i]);
      const torch::Tensor* k = sd.Find("step." + names[i]);
      if (!m && !v && !k) continue;
      if (!m || !v || !k) throw Error("optimizer state of " + names[i] + " is incomplete");
      st[i] = {m->clone(), v->clone(), k->item<int64_t>()};
    }
    opt.SetState(std::move(st));
  } catch (const Error&) {
    throw;
  } catch (const std::exception& ex) {
    throw Error("checkpoint " + c.dir.string() + ": " + FirstLine(ex.what()));
  }
  return state;
}

// ---- validation -------------------------------------------------------------------------------

// The pairs of a validation set (listed when the run starts, so that a bad folder fails at once).
std::vector<BenchmarkPair> ValidationPairs(const train::ValidationSet& set, int max_pairs, const fs::path& scratch) {
  std::error_code ec;
  fs::create_directories(scratch, ec);
  std::vector<BenchmarkPair> pairs = ListBenchmark(ParseBenchmarkKind(set.kind), set.path, "clean", scratch.string());
  if (max_pairs > 0 && static_cast<int>(pairs.size()) > max_pairs) pairs.resize(max_pairs);
  return pairs;
}

// Iterations of the official evaluation protocols (TRAINING.md §1.4, §2.7): RAFT validate_sintel 32,
// validate_kitti / validate_chairs 24; SEA-RAFT its config's eval iters.
int ValidationIters(const nets::FlowNet& net, BenchmarkKind kind, int requested) {
  if (requested > 0) return requested;
  if (dynamic_cast<const nets::Raft*>(&net)) return kind == BenchmarkKind::kSintel ? 32 : 24;
  return net.DefaultIters();
}

nlohmann::json Validate(nets::FlowNet& net, const train::ValidationSet& set, const std::vector<BenchmarkPair>& pairs,
                        int requested_iters) {
  const BenchmarkKind kind = ParseBenchmarkKind(set.kind);
  std::vector<FlowCounts> counts;
  nets::EstimateOptions eo;
  eo.iters = ValidationIters(net, kind, requested_iters);
  eo.scale = 0;  // full resolution (SEA-RAFT's spring presets would halve it; its sintel/kitti configs do not)
  if (kind == BenchmarkKind::kKitti) eo.pad_mode = nets::PadMode::kKitti;
  for (const BenchmarkPair& p : pairs) {
    const cv::Mat3b a = ReadPhoto(p.img1), b = ReadPhoto(p.img2);
    const FlowField gt = ReadFlowFile(p.gt);
    if (gt.flow.size() != a.size() || b.size() != a.size()) throw FileError(p.gt, "size differs from its images");
    cv::Mat1b mask = gt.valid.clone();
    if (!p.valid.empty()) cv::bitwise_and(mask, ReadMaskFile(p.valid), mask);
    nets::FlowOutput out;
    try {
      out = nets::Estimate(net, BgrToRgbTensor(a), BgrToRgbTensor(b), eo);
    } catch (const std::exception& ex) {
      throw FileError(p.img1, "validation: " + FirstLine(ex.what()));
    }
    const torch::Tensor f = out.flow[0].permute({1, 2, 0}).contiguous();
    const cv::Mat2f pred(a.rows, a.cols, reinterpret_cast<cv::Vec2f*>(f.data_ptr<float>()));
    counts.push_back(CountFlowErrors(pred, gt.flow, mask));
  }
  const SetMetrics m = Summarise(counts);
  FlowCounts all;
  for (const auto& c : counts) all.Add(c);
  const double n = std::max<long>(1, all.pixels);
  // Sintel and generated: EPE pooled over all pixels (RAFT validate_sintel); KITTI: per image.
  const double epe = kind == BenchmarkKind::kKitti ? m.epe.per_image : m.epe.pooled;
  return {{"set", set.kind + ":" + set.path}, {"epe", epe},          {"1px", 1.0 - all.over1 / n},
          {"3px", 1.0 - all.over3 / n},       {"5px", 1.0 - all.over5 / n}, {"fl", 100.0 * all.outliers / n},
          {"pairs", static_cast<int>(pairs.size())}, {"iters", eo.iters}};
}

// ---- the run ------------------------------------------------------------------------------------

bool FreezeBn(const TrainOptions& o, const nets::FlowNet& net) {
  if (o.freeze_bn == "yes") return true;
  if (o.freeze_bn == "no") return false;
  // auto: RAFT freezes BatchNorm in every stage but the first (chairs, from scratch); SEA-RAFT never.
  return dynamic_cast<const nets::Raft*>(&net) && !o.init.empty();
}

// Paths as absolute ones, so that config.json (and --resume from another folder, a requeued Slurm
// job...) means the same files.
std::string Absolute(const std::string& p) { return p.empty() ? p : fs::absolute(p).lexically_normal().string(); }
void MakePathsAbsolute(TrainOptions* o) {
  auto items = train::ParseDataSpec(o->data);
  for (auto& it : items) it.path = Absolute(it.path);
  o->data = train::FormatDataSpec(items);
  o->init = Absolute(o->init);
  for (auto& v : o->val) v.path = Absolute(v.path);
}

// A multi-line library message (a checkpoint's key lists) as one line.
std::string OneLine(const std::string& text, size_t max_chars = 1500) {
  std::string out;
  for (char c : text) {
    if (c == '\n') {
      if (!out.empty() && out.back() != ' ') out += "; ";
    } else {
      out += c;
    }
  }
  return FirstLine(out, max_chars);
}

TrainOptions ResolveResume(const TrainOptions& given) {
  const std::string path = train::RunConfigPath(given.out);
  std::error_code ec;
  if (!fs::exists(path, ec))
    throw FileError(path, "not found: --resume needs a run folder written by `flowanything train`");
  TrainOptions o;
  try {
    const auto bytes = ReadFileBytes(path, 1 << 20);
    train::FromJson(nlohmann::json::parse(bytes.begin(), bytes.end()), &o);
  } catch (const nlohmann::json::exception& ex) {
    throw FileError(path, std::string("is not valid JSON: ") + ex.what());
  } catch (const OptionError& ex) {
    throw FileError(path, ex.what());
  }
  // What may change on resume: where the run is, and the machine's resources.
  o.out = given.out;
  o.resume = true;
  if (given.threads > 0) o.threads = given.threads;
  o.workers = given.workers;
  return o;
}

// Data-parallel agreement: runs `f` on this rank; then every rank learns whether any rank failed
// (one small allreduce), so that no rank waits in a collective for a peer that has already
// stopped. Without a group it just runs `f`.
template <typename F>
void OnAllRanks(DataParallelGroup* group, const char* what, F f) {
  std::exception_ptr failure;
  try {
    f();
  } catch (...) {
    failure = std::current_exception();
  }
  if (group) {
    torch::Tensor flag = torch::tensor({failure ? 1.0f : 0.0f});
    group->AllreduceSum(flag);
    if (!failure && flag.item<float>() > 0)
      throw Error(std::string(what) + ": another process of the run failed (its message says why)");
  }
  if (failure) std::rethrow_exception(failure);
}

void Run(const TrainOptions& given, const train::TrainCallbacks& cb, train::TrainResult* result) {
  const DistributedEnv env = DistributedEnv::FromEnvironment();
  TrainOptions o = given.resume ? ResolveResume(given) : given;
  o.Check();
  if (o.batch % env.world_size)
    throw OptionError("batch", ": " + std::to_string(o.batch) + " is not divisible by the " +
                                   std::to_string(env.world_size) + " processes");
  if (!o.resume) MakePathsAbsolute(&o);
  const bool rank0 = env.rank == 0;
  auto info = [&](const std::string& s) {
    if (rank0 && cb.info) cb.info(s);
  };
  const fs::path out(o.out), ckpt_dir = train::RunCheckpointDir(o.out);

  // The rendezvous comes first, so that a failure of any rank below reaches all of them.
  std::unique_ptr<DataParallelGroup> group;
  if (env.world_size > 1) group = std::make_unique<DataParallelGroup>(env);

  // The run folder: refused when it already holds a run (unless resuming), locked for the run.
  std::optional<DirLock> lock;
  OnAllRanks(group.get(), "the run folder", [&] {
    if (!rank0) return;
    std::error_code ec;
    if (!o.resume && (fs::exists(train::RunLogPath(o.out), ec) || !ListCheckpoints(ckpt_dir).empty()))
      throw FileError(o.out, "already holds a training run (use --resume to continue it, or another --out)");
    fs::create_directories(ckpt_dir, ec);
    if (!fs::is_directory(ckpt_dir, ec)) throw FileError(o.out, "cannot create the run folder");
    lock.emplace(o.out, "flowanything train");
    for (const auto& e : fs::directory_iterator(ckpt_dir, ec))  // debris of a kill while writing
      if (e.path().extension() == ".partial") fs::remove_all(e.path(), ec);
  });

  const int local = env.local_world_size;
  const int threads = o.threads > 0 ? o.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / local);
  torch::set_num_threads(threads);

  // Data and validation sets first: a bad spec or folder fails before the model is built.
  train::TrainingDataOptions dopt;
  dopt.spec = o.data;
  dopt.crop_h = o.crop_h;
  dopt.crop_w = o.crop_w;
  dopt.augment = o.augment;
  dopt.seed = o.seed;
  std::optional<train::TrainingData> data_holder;
  std::vector<std::vector<BenchmarkPair>> val_pairs(o.val.size());
  OnAllRanks(group.get(), "the training data", [&] {
    data_holder.emplace(dopt);
    if (rank0)
      for (size_t i = 0; i < o.val.size(); ++i) val_pairs[i] = ValidationPairs(o.val[i], o.val_max_pairs, out / ".val-scratch");
  });
  const train::TrainingData& data = *data_holder;

  torch::manual_seed(o.seed);
  std::shared_ptr<nets::FlowNet> net;
  std::optional<nets::AdamW> opt;
  bool freeze = false;
  int64_t start = 0, skipped_total = 0;
  std::vector<nlohmann::json> keep_log;
  const int64_t schedule_total = o.steps + 100;  // as the official fetch_optimizer
  OnAllRanks(group.get(), "the model", [&] {
    try {
      net = nets::MakeFlowNet(o.model);
    } catch (const std::invalid_argument& ex) {
      throw OptionError("model", ": " + FirstLine(ex.what()));
    }
    freeze = FreezeBn(o, *net);
    nets::AdamWOptions ao;
    ao.weight_decay = o.wd;
    ao.eps = o.epsilon;
    opt.emplace(net->UniqueParameters(), ao);
    const auto cps = o.resume ? ListCheckpoints(ckpt_dir) : std::vector<CheckpointRef>{};
    if (!cps.empty()) {  // the checkpoint has everything: --init is not read again
      const nlohmann::json st = ReadCheckpoint(cps.back(), *net, *opt);
      start = st["step"].get<int64_t>();
      skipped_total = st.value("skipped", int64_t{0});
    } else if (!o.init.empty()) {
      try {
        nets::LoadWeights(*net, o.init);
      } catch (const std::exception& ex) {
        throw Error(OneLine(ex.what()));
      }
    }
    net->train();
    if (freeze) net->FreezeBn();
    if (o.resume && rank0) {
      std::error_code ec;
      if (fs::exists(train::RunLogPath(o.out), ec))
        for (const auto& l : ReadJsonLines(train::RunLogPath(o.out), JsonLinesMode::kLenient))
          if (l.value.value("step", int64_t{0}) <= start) keep_log.push_back(l.value);
    }
  });
  nets::AdamW& optimizer = *opt;
  if (group) {
    // Every rank must start from the same step (a checkpoint folder every rank can read).
    torch::Tensor steps = torch::tensor({static_cast<double>(start)}, torch::kDouble);
    group->AllreduceSum(steps);
    if (steps.item<double>() != static_cast<double>(start) * env.world_size)
      throw Error("the processes found different checkpoints in " + ckpt_dir.string() +
                  " (this one: step " + std::to_string(start) + "); the run folder must be shared by all machines");
    if (start == 0) {  // the same initial weights everywhere (they are already: same seed; made sure)
      torch::NoGradGuard ng;
      std::vector<torch::Tensor> ts;
      for (const auto& e : nets::ModuleStateDict(*net).entries) ts.push_back(e.second);
      group->Broadcast(ts);
    }
  }
  if (o.resume) info("resuming " + o.out + " at step " + std::to_string(start) + " of " + std::to_string(o.steps));

  std::optional<JsonLinesFile> log;
  OnAllRanks(group.get(), "the run files", [&] {
    if (!rank0) return;
    const std::string cfg = ToJson(o).dump(2) + "\n";
    const std::string cfg_path = train::RunConfigPath(o.out), tmp = cfg_path + ".partial";
    WriteFileBytes(tmp, cfg.data(), cfg.size());
    std::error_code ec;
    fs::rename(tmp, cfg_path, ec);
    if (ec) throw FileError(cfg_path, "cannot write (" + ec.message() + ")");
    log.emplace(train::RunLogPath(o.out), keep_log);
    if (start == 0) {  // the weights the run starts from (random init or --init), for before/after comparisons
      const std::string init_path = (out / "initial.pth").string(), init_tmp = init_path + ".partial.pth";
      nets::SaveWeights(*net, init_tmp);
      fs::rename(init_tmp, init_path, ec);
      if (ec) throw FileError(init_path, "cannot write (" + ec.message() + ")");
    }
  });

  const int per_rank = o.batch / env.world_size;
  info("training " + net->Name() + " (" + std::to_string(net->ParameterCount()) + " parameters) on " +
       data.Describe() + "; batch " + std::to_string(o.batch) +
       (env.world_size > 1 ? " over " + std::to_string(env.world_size) + " processes" : "") + ", crop " +
       std::to_string(o.crop_h) + "x" + std::to_string(o.crop_w) + ", " + std::to_string(threads) + " threads, BatchNorm " +
       (freeze ? "frozen" : "training"));
  for (const std::string& note : data.Notes()) info("warning: " + note);
  for (size_t i = 0; i < o.val.size(); ++i)
    info("validation set " + o.val[i].kind + ":" + o.val[i].path + ": " + std::to_string(val_pairs[i].size()) + " pairs");

  nets::LossOptions lo;
  lo.gamma = o.gamma;
  lo.max_flow = o.max_flow;
  nets::ForwardOptions fo;
  fo.iters = o.iters;
  const std::vector<torch::Tensor>& params = optimizer.params();

  auto checkpoint = [&](int64_t step) {
    if (!rank0) return;
    const nlohmann::json state = {{"format", kCheckpointFormat},
                                  {"step", step},
                                  {"model", o.model},
                                  {"lr_next", nets::OneCycleLr(step, schedule_total, o.lr)},
                                  {"schedule_total", schedule_total},
                                  {"samples_seen", step * o.batch},
                                  {"skipped", skipped_total},
                                  {"world_size", env.world_size},
                                  {"rng", "counter-based: sample k of the run is drawn and augmented from (seed, k); "
                                          "the data position is step * batch"}};
    WriteCheckpoint(ckpt_dir, step, *net, optimizer, state);
    auto cps = ListCheckpoints(ckpt_dir);
    std::error_code ec;
    for (size_t i = 0; i + static_cast<size_t>(o.keep_checkpoints) < cps.size(); ++i) fs::remove_all(cps[i].dir, ec);
  };
  auto validate = [&](int64_t step) {
    if (!rank0 || o.val.empty()) return;
    for (size_t i = 0; i < o.val.size(); ++i) {
      nlohmann::json line = Validate(*net, o.val[i], val_pairs[i], o.val_iters);
      line["kind"] = "val";
      line["step"] = step;
      log->Append(line);
      info("step " + std::to_string(step) + " validation " + line["set"].get<std::string>() + ": EPE " +
           std::to_string(line["epe"].get<double>()));
    }
    net->train();
    if (freeze) net->FreezeBn();
  };

  train::BatchLoader loader(data, start, o.batch, env.rank * per_rank, per_rank, o.workers, 2);
  const auto t_run = std::chrono::steady_clock::now();
  int64_t step = start, nonfinite_in_a_row = 0;
  bool stopped = false;
  while (step < o.steps) {
    const auto t0 = std::chrono::steady_clock::now();
    const train::Batch batch = loader.Next();
    const double lr = nets::OneCycleLr(step, schedule_total, o.lr);
    double loss = 0, grad_norm = 0;
    nets::LossMetrics m;
    int64_t skipped = static_cast<int64_t>(batch.skipped.size());
    bool stop = cb.stop_requested && cb.stop_requested();
    try {
      const BatchTensors bt = ToTensors(batch);
      optimizer.ZeroGrad();
      nets::SequenceLoss l = nets::ComputeSequenceLoss(*net, net->Forward(bt.image1, bt.image2, fo), bt.flow, bt.valid, lo);
      l.loss.backward();
      loss = l.loss.item<double>();
      m = l.metrics;
      if (group) {
        // One collective per step: every gradient and the step's figures in one buffer.
        torch::NoGradGuard ng;
        std::vector<torch::Tensor> parts;
        for (const auto& p : params)
          parts.push_back(p.grad().defined() ? p.grad().reshape(-1) : torch::zeros({p.numel()}));
        parts.push_back(torch::tensor({loss, m.epe, m.px1, m.px3, m.px5, static_cast<double>(skipped), stop ? 1.0 : 0.0},
                                      torch::kDouble)
                            .to(torch::kFloat));
        torch::Tensor flat = torch::cat(parts);
        group->AllreduceSum(flat);
        const int64_t ngrad = flat.numel() - 7;
        flat.narrow(0, 0, ngrad).div_(env.world_size);
        int64_t off = 0;
        for (const auto& p : params) {
          const int64_t n = p.numel();
          // (A parameter without a gradient on this rank gets the average: none do in these models.)
          if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
          p.mutable_grad().copy_(flat.narrow(0, off, n).view_as(p));
          off += n;
        }
        const auto stats = flat.narrow(0, ngrad, 7).to(torch::kDouble);
        const double w = env.world_size;
        loss = stats[0].item<double>() / w;
        m = {stats[1].item<double>() / w, stats[2].item<double>() / w, stats[3].item<double>() / w,
             stats[4].item<double>() / w};
        skipped = static_cast<int64_t>(stats[5].item<double>() + 0.5);
        stop = stats[6].item<double>() > 0;
      }
      grad_norm = o.clip > 0 ? nets::ClipGradNorm(params, o.clip) : nets::ClipGradNorm(params, 1e30);
    } catch (const c10::Error& ex) {
      throw Error("step " + std::to_string(step + 1) + " (" + std::to_string(per_rank) + " samples of " +
                  std::to_string(o.crop_h) + "x" + std::to_string(o.crop_w) + "): " + FirstLine(ex.what()));
    }
    // A NaN/inf loss or gradient (e.g. a batch without one valid pixel) would poison the weights:
    // the step is skipped (all ranks agree: the figures were reduced), and a run of them is an error.
    const bool finite = std::isfinite(loss) && std::isfinite(grad_norm);
    if (finite) {
      optimizer.Step(lr);
      nonfinite_in_a_row = 0;
    } else if (++nonfinite_in_a_row >= 20) {
      throw Error("step " + std::to_string(step + 1) + ": 20 steps in a row had a non-finite loss or gradient");
    }
    ++step;
    skipped_total += skipped;
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (rank0) {
      for (const auto& s : batch.skipped) info("skipped: " + s);
      if (!finite) info("step " + std::to_string(step) + ": non-finite loss or gradient; the update was skipped");
      if (step % o.log_every == 0 || step == o.steps || !finite) {
        nlohmann::json line = {{"kind", "train"},
                               {"step", step},
                               {"loss", loss},
                               {"epe", m.epe},
                               {"1px", m.px1},
                               {"3px", m.px3},
                               {"5px", m.px5},
                               {"lr", lr},
                               {"grad_norm", grad_norm},
                               {"s_per_step", dt},
                               {"samples_per_s", o.batch / dt},
                               {"skipped", skipped_total},
                               {"time", std::chrono::duration<double>(std::chrono::steady_clock::now() - t_run).count()}};
        if (!finite) line["update_skipped"] = true;
        log->Append(line);
      }
      if (cb.on_step) cb.on_step({step, o.steps, start, loss, dt});
    }
    // Validation before the checkpoint: a kill in between repeats both after --resume (the log is cut
    // back to the checkpoint's step), never leaves a checkpointed step without its validation.
    if ((o.val_every > 0 && step % o.val_every == 0) || step == o.steps) validate(step);
    if (step % o.checkpoint_every == 0 || step == o.steps || stop) checkpoint(step);
    if (stop && step < o.steps) {
      stopped = true;
      info("stopped at step " + std::to_string(step) + "; continue with --resume --out " + o.out);
      break;
    }
  }
  result->steps_done = step;
  result->stopped = stopped;
  if (!stopped && rank0) {
    const std::string final_path = train::RunFinalWeightsPath(o.out, o.model), tmp = final_path + ".partial.pth";
    nets::SaveWeights(*net, tmp);
    std::error_code ec;
    fs::rename(tmp, final_path, ec);
    if (ec) throw FileError(final_path, "cannot write (" + ec.message() + ")");
    result->final_weights = final_path;
  }
  if (group) group->Barrier();
}

}  // namespace

void RunTrainingEntry(const train::TrainOptions& options, const train::TrainCallbacks& callbacks,
                      train::TrainResult* result) {
  try {
    Run(options, callbacks, result);
  } catch (const Error&) {
    throw;
  } catch (const nets::CheckpointError& ex) {
    throw Error(OneLine(ex.what()));
  } catch (const std::invalid_argument& ex) {
    throw Error(OneLine(ex.what()));
  } catch (const c10::Error& ex) {  // a collective that failed (a peer gone, a timeout), memory...
    throw Error("training: " + FirstLine(ex.what()));
  }
}

}  // namespace fa
