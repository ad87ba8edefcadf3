// `flowanything train`: the training loop of the official RAFT / SEA-RAFT trainers in C++ (the
// plugin side; options, data and augmentation are torch-free in train/). One step: batch from the
// loader threads -> forward in train mode -> sequence loss -> backward -> (data-parallel: one
// allreduce of the gradients and the step's figures) -> clip -> AdamW at the OneCycle rate.
// Checkpoints hold everything a resume needs; only rank 0 writes files.
#include <torch/cuda.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <thread>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/datasets/benchmarks.h"
#include "flowanything/estimation/flow_method.h"
#include "flowanything/eval/metrics.h"
#include "flowanything/io/file.h"
#include "flowanything/io/file_ref.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/image_io.h"
#include "flowanything/torch/trainer.h"
#include "flowanything/nets/checkpoint.h"
#include "flowanything/nets/flow_net.h"
#include "flowanything/nets/memory_policy.h"
#include "flowanything/nets/raft.h"
#include "flowanything/nets/tiling.h"
#include "flowanything/nets/training.h"
#include "flowanything/torch/distributed.h"
#include "flowanything/torch/run_folder.h"
#include "flowanything/train/train_callbacks.h"
#include "flowanything/train/data_spec.h"
#include "flowanything/train/run_files.h"
#include "flowanything/train/train_options.h"
#include "flowanything/train/training_data.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

namespace fs = std::filesystem;
using train::TrainOptions;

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
// The batch on `device`: on a GPU through pinned host memory, copied asynchronously (the copies
// queue ahead of the forward pass on the same stream).
BatchTensors ToTensors(const train::Batch& b, const torch::Device& device) {
  std::vector<torch::Tensor> i1, i2, fl, va;
  for (const auto& s : b.samples) {
    i1.push_back(ImageTensor(s.img1));
    i2.push_back(ImageTensor(s.img2));
    fl.push_back(FlowTensor(s.flow));
    va.push_back(ValidTensor(s.valid));
  }
  auto put = [&](const std::vector<torch::Tensor>& parts) {
    torch::Tensor t = torch::stack(parts);
    return device.is_cpu() ? t : t.pin_memory().to(device, /*non_blocking=*/true);
  };
  return {put(i1), put(i2), put(fl), put(va)};
}

torch::Tensor BgrToRgbTensor(const cv::Mat3b& bgr) {
  return ImageTensor(bgr).flip({0});  // channel order BGR -> RGB
}

// ---- validation -------------------------------------------------------------------------------

// The pairs of a validation set (listed when the run starts, so that a bad folder fails at once):
// the pairs `flowanything eval --model` reads, webdataset members in place.
std::vector<SampleRef> ValidationPairs(const train::ValidationSet& set, int max_pairs) {
  std::vector<SampleRef> pairs = ListBenchmark(ParseBenchmarkKind(set.kind), set.path, "clean");
  if (max_pairs > 0 && static_cast<int>(pairs.size()) > max_pairs) pairs.resize(max_pairs);
  return pairs;
}

// Iterations of the official evaluation protocols (TRAINING.md §1.4, §2.7): RAFT validate_sintel 32,
// validate_kitti / validate_chairs 24; SEA-RAFT its config's eval iters.
int ValidationIters(const nets::FlowNet& net, BenchmarkKind kind, int requested) {
  if (requested > 0) return requested;
  if (dynamic_cast<const nets::Raft*>(&net)) return kind == BenchmarkKind::kSintel ? 32 : 24;  // also chairs, generated
  return net.DefaultIters();
}

train::ValLogLine Validate(nets::FlowNet& net, const train::ValidationSet& set, const std::vector<SampleRef>& pairs,
                        int requested_iters) {
  const BenchmarkKind kind = ParseBenchmarkKind(set.kind);
  std::vector<FlowCounts> counts;
  nets::EstimateOptions eo;
  eo.iters = ValidationIters(net, kind, requested_iters);
  eo.scale = 0;  // full resolution (SEA-RAFT's spring presets would halve it; its sintel/kitti configs do not)
  if (kind == BenchmarkKind::kKitti) eo.pad_mode = nets::PadMode::kKitti;
  // FlowFormer++ validates on tiles, as its official evaluation (OfficialEvalProtocol).
  const EvalProtocol protocol = OfficialEvalProtocol(net.Name(), set.kind);
  nets::TileOptions tiles;
  tiles.tile_h = protocol.tile_h;
  tiles.tile_w = protocol.tile_w;
  for (const SampleRef& p : pairs) {
    const cv::Mat3b a = ReadPhotoRef(p.img1), b = ReadPhotoRef(p.img2);
    const FlowField gt = ReadFlowRef(p.flow);
    if (gt.flow.size() != a.size() || b.size() != a.size()) throw FileError(p.flow.Describe(), "size differs from its images");
    cv::Mat1b mask = gt.valid.clone();
    if (!p.valid.empty()) cv::bitwise_and(mask, ReadMaskRef(p.valid), mask);
    nets::FlowOutput out;
    try {
      out = protocol.tile_h > 0 ? nets::EstimateTiled(net, BgrToRgbTensor(a), BgrToRgbTensor(b), tiles, eo)
                                : nets::Estimate(net, BgrToRgbTensor(a), BgrToRgbTensor(b), eo);
    } catch (const std::exception& ex) {
      throw FileError(p.img1.Describe(), "validation: " + FirstLine(ex.what()));
    }
    const torch::Tensor f = out.flow[0].permute({1, 2, 0}).cpu().contiguous();
    const cv::Mat2f pred(a.rows, a.cols, reinterpret_cast<cv::Vec2f*>(f.data_ptr<float>()));
    counts.push_back(CountFlowErrors(pred, gt.flow, mask));
  }
  const SetMetrics m = Summarise(counts);
  FlowCounts all;
  for (const auto& c : counts) all.Add(c);
  const double n = std::max<long>(1, all.pixels);
  // Sintel and generated: EPE pooled over all pixels (RAFT validate_sintel); KITTI: per image.
  const double epe = kind == BenchmarkKind::kKitti ? m.epe.per_image : m.epe.pooled;
  train::ValLogLine line;
  line.set = set.kind + ":" + set.path;
  line.epe = epe;
  line.px1 = 1.0 - all.over1 / n;
  line.px3 = 1.0 - all.over3 / n;
  line.px5 = 1.0 - all.over5 / n;
  line.fl = 100.0 * all.outliers / n;
  line.pairs = static_cast<double>(pairs.size());
  line.iters = eo.iters;
  return line;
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
    throw FileError(path, "not found: resuming needs a run folder written by `flowanything train`");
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
  if (!given.device.empty()) o.device = given.device;  // checkpoints are the same files on every device
  return o;
}

// The trainer in named parts. Run() reads as the official loop: Setup, then per step the batch,
// Step, Log, MaybeValidate, MaybeCheckpoint, then Finish. Rank 0 alone holds the run folder and
// the log; every rank runs Setup and Step (the collectives).
class Trainer {
 public:
  struct StepResult {
    StepFigures figures;    // the whole step's (reduced over the ranks)
    double lr = 0, grad_norm = 0;
    bool finite = true;     // false: the update was skipped
  };

  Trainer(const TrainOptions& given, const train::TrainCallbacks& cb)
      : env_(DistributedEnv::FromEnvironment()), cb_(cb), rank0_(env_.rank == 0) {
    o_ = given.resume ? ResolveResume(given) : given;
    o_.Check();
    if (o_.batch % env_.world_size)
      throw OptionError("batch", ": " + std::to_string(o_.batch) + " is not divisible by the " +
                                     std::to_string(env_.world_size) + " processes");
    if (!o_.resume) MakePathsAbsolute(&o_);
    per_rank_ = o_.batch / env_.world_size;
    schedule_total_ = o_.steps + 100;  // as the official fetch_optimizer
  }

  const TrainOptions& options() const { return o_; }
  int64_t step() const { return step_; }

  // Everything before the first step, in an order where any rank's failure reaches all of them:
  // the rendezvous, the run folder, threads, data and validation lists, the model (resumed or
  // initialised), agreement on the start, the run files.
  void Setup() {
    SetupDevice();
    if (env_.world_size > 1) group_ = std::make_unique<DataParallelGroup>(env_, device_);
    OnAllRanks(group_.get(), "the run folder", [&] {
      if (rank0_) folder_.emplace(o_.out, o_.resume);
    });
    threads_ = o_.threads > 0 ? o_.threads
                              : std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / env_.local_world_size);
    torch::set_num_threads(threads_);
    nets::KeepFreedMemoryForReuse();
    SetupData();
    SetupModel();
    if (group_) {
      AgreeOnStart(*group_, start_, train::RunCheckpointDir(o_.out));
      if (start_ == 0) {
        std::vector<torch::Tensor> ts;
        for (const auto& e : nets::ModuleStateDict(*net_).entries) ts.push_back(e.second);
        BroadcastInitialWeights(*group_, std::move(ts));
      }
    }
    if (o_.resume) Info("resuming " + o_.out + " at step " + std::to_string(start_) + " of " + std::to_string(o_.steps));
    OnAllRanks(group_.get(), "the run files", [&] {
      if (!rank0_) return;
      folder_->WriteConfig(o_);
      log_.emplace(train::RunLogPath(o_.out), keep_log_);
      if (start_ == 0) folder_->WriteInitialWeights(*net_);  // for before/after comparisons
    });
    DescribeRun();
    lo_.gamma = o_.gamma;
    lo_.max_flow = o_.max_flow;
    fo_.iters = o_.iters;
    step_ = start_;
    t_run_ = std::chrono::steady_clock::now();
  }

  train::BatchLoader MakeLoader() const {
    return train::BatchLoader(*data_, start_, o_.batch, env_.rank * per_rank_, per_rank_, o_.workers, 2);
  }

  // Forward (under autocast with --precision bf16/fp16), sequence loss in float32, backward (of the
  // scaled loss with fp16), (data-parallel) gradient averaging, unscaling, clipping, and the update
  // at the OneCycle rate, unless the loss or gradient is not finite: then the update is skipped on
  // every rank (they reduced the same figures), and 20 such steps in a row are an error. With fp16
  // a non-finite gradient of a finite loss is the loss scaler's overflow: the step is skipped and
  // the scale halved, as GradScaler does, and it does not count towards the 20.
  StepResult Step(const train::Batch& batch, bool stop_requested) {
    StepResult r;
    r.lr = nets::OneCycleLr(step_, schedule_total_, o_.lr);
    r.figures.skipped = static_cast<int64_t>(batch.skipped.size());
    r.figures.stop = stop_requested;
    nets::LossScaler* scaler = scaler_ ? &*scaler_ : nullptr;
    try {
      const BatchTensors bt = ToTensors(batch, device_);
      const nets::SequenceLoss l = nets::BackwardPass(*net_, *opt_, bt.image1, bt.image2, bt.flow, bt.valid, fo_, lo_, amp_dtype_, scaler);
      r.figures.loss = l.loss.item<double>();
      r.figures.epe = l.metrics.epe;
      r.figures.px1 = l.metrics.px1;
      r.figures.px3 = l.metrics.px3;
      r.figures.px5 = l.metrics.px5;
      if (group_) r.figures = AverageGradients(*group_, opt_->params(), r.figures);
      const nets::UpdateResult u = nets::ApplyUpdate(*opt_, scaler, o_.clip > 0 ? o_.clip : 1e30, r.lr, std::isfinite(r.figures.loss));
      r.grad_norm = u.grad_norm;
      r.finite = u.applied;
    } catch (const c10::Error& ex) {
      throw Error("step " + std::to_string(step_ + 1) + " (" + std::to_string(per_rank_) + " samples of " +
                  std::to_string(o_.crop_h) + "x" + std::to_string(o_.crop_w) + "): " + FirstLine(ex.what()));
    }
    // GradScaler would halve the scale forever when the gradients are not finite at any scale
    // (a NaN from the backward pass itself); at 2^-24 that is the case, whatever the loss.
    if (scaler_ && scaler_->scale() < std::ldexp(1.0, -24))
      throw Error("step " + std::to_string(step_ + 1) + ": the fp16 loss scale fell below 2^-24: the gradients are not "
                  "finite at any scale; try --precision bf16 or fp32");
    if (r.finite) {
      nonfinite_in_a_row_ = 0;
    } else if (std::isfinite(r.figures.loss) && scaler_) {
      // the scaler's overflow (the scale was halved)
    } else if (++nonfinite_in_a_row_ >= 20) {
      throw Error("step " + std::to_string(step_ + 1) + ": 20 steps in a row had a non-finite loss or gradient");
    }
    ++step_;
    skipped_total_ += r.figures.skipped;
    return r;
  }

  // Rank 0: messages, a train line of log.jsonl every --log-every steps (and the last and any
  // skipped update), the progress callback. `seconds`: the step's wall time, data wait included.
  void Log(const StepResult& r, const train::Batch& batch, double seconds) {
    if (!rank0_) return;
    for (const auto& s : batch.skipped) Info("skipped: " + s);
    if (!r.finite) Info("step " + std::to_string(step_) + ": non-finite loss or gradient; the update was skipped");
    if (step_ % o_.log_every == 0 || step_ == o_.steps || !r.finite) {
      train::TrainLogLine line;
      line.step = step_;
      line.loss = r.figures.loss;
      line.epe = r.figures.epe;
      line.px1 = r.figures.px1;
      line.px3 = r.figures.px3;
      line.px5 = r.figures.px5;
      line.lr = r.lr;
      line.grad_norm = r.grad_norm;
      line.s_per_step = seconds;
      line.samples_per_s = o_.batch / seconds;
      line.skipped = static_cast<double>(skipped_total_);
      line.time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_run_).count();
      line.update_skipped = !r.finite;
      log_->Append(line.ToJson());
    }
    if (cb_.on_step) cb_.on_step({step_, o_.steps, start_, r.figures.loss, seconds});
  }

  // Validation every --val-every steps and at the end. It comes before the checkpoint: a kill in
  // between repeats both after --resume (the log is cut back to the checkpoint's step), never
  // leaves a checkpointed step without its validation.
  void MaybeValidate() {
    if ((o_.val_every <= 0 || step_ % o_.val_every != 0) && step_ != o_.steps) return;
    if (!rank0_ || o_.val.empty()) return;
    for (size_t i = 0; i < o_.val.size(); ++i) {
      train::ValLogLine line = Validate(*net_, o_.val[i], val_pairs_[i], o_.val_iters);
      line.step = step_;
      log_->Append(line.ToJson());
      Info("step " + std::to_string(step_) + " validation " + line.set + ": EPE " + std::to_string(line.epe));
    }
    net_->train();
    if (freeze_) net_->FreezeBn();
  }

  void MaybeCheckpoint(bool stop) {
    if (step_ % o_.checkpoint_every != 0 && step_ != o_.steps && !stop) return;
    if (!rank0_) return;
    train::CheckpointState state;
    state.step = step_;
    state.model = o_.model;
    state.lr_next = nets::OneCycleLr(step_, schedule_total_, o_.lr);
    state.schedule_total = schedule_total_;
    state.samples_seen = step_ * o_.batch;
    state.skipped = skipped_total_;
    state.world_size = env_.world_size;
    if (scaler_) {
      state.loss_scale = scaler_->scale();
      state.loss_scale_growth = scaler_->growth_tracker();
    }
    folder_->WriteCheckpoint(state, *net_, *opt_, o_.keep_checkpoints);
  }

  // The final weights (not when stopped early: --resume goes on from the checkpoint), then all
  // ranks leave together.
  void Finish(bool stopped, train::TrainResult* result) {
    result->steps_done = step_;
    result->stopped = stopped;
    if (!stopped && rank0_) result->final_weights = folder_->WriteFinalWeights(*net_);
    if (group_) group_->Barrier();
  }

 private:
  void Info(const std::string& s) const {
    if (rank0_ && cb_.info) cb_.info(s);
  }

  // --device and --precision: the device (data-parallel CUDA runs: cuda:LOCAL_RANK unless a GPU is
  // named) and the autocast type, checked before anything is read or connected.
  void SetupDevice() {
    std::string name = o_.device;
    // One GPU per process: cuda:LOCAL_RANK, or cuda:0 where each process sees only its own GPU
    // (Slurm --gpus-per-task, Kubernetes).
    if (env_.world_size > 1 && (name == "cuda" || (name == "auto" && nets::ResolveDevice("auto").is_cuda())))
      name = "cuda:" + std::to_string(torch::cuda::device_count() == 1 ? 0 : env_.local_rank);
    try {
      device_ = nets::ResolveDevice(name);
    } catch (const std::invalid_argument& ex) {
      throw OptionError("device", ": " + FirstLine(ex.what()));
    }
    if (o_.precision == "bf16") amp_dtype_ = at::kBFloat16;
    if (o_.precision == "fp16") {
      if (!device_.is_cuda())
        throw OptionError("precision", ": fp16 needs a CUDA device (--device cuda); on the CPU autocast runs in bf16");
      amp_dtype_ = at::kHalf;
      scaler_.emplace();
    }
  }

  // Data and validation sets first: a bad spec or folder fails before the model is built.
  void SetupData() {
    train::TrainingDataOptions dopt;
    dopt.spec = o_.data;
    dopt.crop_h = o_.crop_h;
    dopt.crop_w = o_.crop_w;
    dopt.augment = o_.augment;
    dopt.seed = o_.seed;
    val_pairs_.resize(o_.val.size());
    OnAllRanks(group_.get(), "the training data", [&] {
      data_.emplace(dopt);
      if (rank0_)
        for (size_t i = 0; i < o_.val.size(); ++i)
          val_pairs_[i] = ValidationPairs(o_.val[i], o_.val_max_pairs);
    });
  }

  // The model from the seed, then the newest checkpoint (resume: it has everything, --init is not
  // read again) or --init.
  void SetupModel() {
    torch::manual_seed(o_.seed);
    OnAllRanks(group_.get(), "the model", [&] {
      try {
        net_ = nets::MakeFlowNet(o_.model);
      } catch (const std::invalid_argument& ex) {
        throw OptionError("model", ": " + FirstLine(ex.what()));
      }
      net_->to(device_);  // initialised on the CPU from the seed: the same weights on every device
      freeze_ = FreezeBn(o_, *net_);
      nets::AdamWOptions ao;
      ao.weight_decay = o_.wd;
      ao.eps = o_.epsilon;
      opt_.emplace(net_->UniqueParameters(), ao);
      const auto cps = o_.resume ? ListCheckpoints(train::RunCheckpointDir(o_.out)) : std::vector<CheckpointRef>{};
      if (!cps.empty()) {
        const train::CheckpointState st = ReadCheckpoint(cps.back(), *net_, *opt_);
        start_ = st.step;
        skipped_total_ = st.skipped;
        if (scaler_ && st.loss_scale > 0) scaler_->SetState(st.loss_scale, st.loss_scale_growth);
      } else if (!o_.init.empty()) {
        try {
          nets::LoadWeights(*net_, o_.init);
        } catch (const std::exception& ex) {
          throw Error(OneLine(ex.what()));
        }
      }
      net_->train();
      if (freeze_) net_->FreezeBn();
      if (o_.resume && rank0_) keep_log_ = folder_->LogUpTo(start_);
    });
  }

  void DescribeRun() const {
    const char* wait_env = std::getenv("OMP_WAIT_POLICY");  // the wait this process runs under
    const std::string wait = wait_env ? wait_env : "unset";
    Info("training " + net_->Name() + " (" + std::to_string(net_->ParameterCount()) + " parameters) on " +
         data_->Describe() + "; batch " + std::to_string(o_.batch) +
         (env_.world_size > 1 ? " over " + std::to_string(env_.world_size) + " processes" : "") + ", crop " +
         std::to_string(o_.crop_h) + "x" + std::to_string(o_.crop_w) + ", " + std::to_string(threads_) +
         " threads (OMP_WAIT_POLICY=" + wait + "), BatchNorm " + (freeze_ ? "frozen" : "training") +
         (device_.is_cpu() ? "" : ", on " + device_.str()) + (o_.precision == "fp32" ? "" : ", " + o_.precision));
    for (const std::string& note : data_->Notes()) Info("warning: " + note);
    for (size_t i = 0; i < o_.val.size(); ++i)
      Info("validation set " + o_.val[i].kind + ":" + o_.val[i].path + ": " + std::to_string(val_pairs_[i].size()) +
           " pairs");
  }

  TrainOptions o_;
  const DistributedEnv env_;
  const train::TrainCallbacks& cb_;
  const bool rank0_;
  int per_rank_ = 0, threads_ = 1;
  int64_t schedule_total_ = 0;
  std::unique_ptr<DataParallelGroup> group_;
  std::optional<RunFolder> folder_;  // rank 0
  std::optional<train::TrainingData> data_;
  std::vector<std::vector<SampleRef>> val_pairs_;
  std::shared_ptr<nets::FlowNet> net_;
  std::optional<nets::AdamW> opt_;
  torch::Device device_ = torch::kCPU;
  at::ScalarType amp_dtype_ = at::kFloat;    // kFloat: no autocast
  std::optional<nets::LossScaler> scaler_;  // fp16
  bool freeze_ = false;
  int64_t start_ = 0, step_ = 0, skipped_total_ = 0, nonfinite_in_a_row_ = 0;
  std::vector<nlohmann::json> keep_log_;
  std::optional<JsonLinesFile> log_;  // rank 0
  nets::LossOptions lo_;
  nets::ForwardOptions fo_;
  std::chrono::steady_clock::time_point t_run_;
};

void Run(const TrainOptions& given, const train::TrainCallbacks& cb, train::TrainResult* result) {
  Trainer trainer(given, cb);
  trainer.Setup();
  train::BatchLoader loader = trainer.MakeLoader();
  bool stopped = false;
  while (trainer.step() < trainer.options().steps) {
    const auto t0 = std::chrono::steady_clock::now();
    const train::Batch batch = loader.Next();
    const Trainer::StepResult r = trainer.Step(batch, cb.stop_requested && cb.stop_requested());
    trainer.Log(r, batch, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    trainer.MaybeValidate();
    trainer.MaybeCheckpoint(r.figures.stop);
    if (r.figures.stop && trainer.step() < trainer.options().steps) {
      stopped = true;
      break;
    }
  }
  trainer.Finish(stopped, result);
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
