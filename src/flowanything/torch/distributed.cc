#include "flowanything/torch/distributed.h"

#if defined(FA_WITH_GLOO)
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#endif
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#include <torch/torch.h>
#if defined(FA_WITH_NCCL)
#include <c10/cuda/CUDAFunctions.h>
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif

#include <chrono>
#include <cstdlib>
#include <string>

#include "flowanything/util/error.h"

namespace fa {
namespace {

bool Env(const char* name, std::string* value) {
  const char* v = std::getenv(name);
  if (!v || !*v) return false;
  *value = v;
  return true;
}

int EnvInt(const char* name, int fallback, int lo, int hi) {
  std::string v;
  if (!Env(name, &v)) return fallback;
  char* end = nullptr;
  const long x = std::strtol(v.c_str(), &end, 10);
  if (*end || x < lo || x > hi)
    throw Error(std::string("environment variable ") + name + "='" + v + "' is not an integer in [" +
                std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return static_cast<int>(x);
}

}  // namespace

DistributedEnv DistributedEnv::FromEnvironment() {
  DistributedEnv e;
  std::string v;
  if (Env("WORLD_SIZE", &v)) {
    e.world_size = EnvInt("WORLD_SIZE", 1, 1, 65536);
    e.rank = EnvInt("RANK", 0, 0, e.world_size - 1);
    e.local_world_size = EnvInt("LOCAL_WORLD_SIZE", 1, 1, e.world_size);
  } else if (Env("SLURM_NTASKS", &v)) {
    e.world_size = EnvInt("SLURM_NTASKS", 1, 1, 65536);
    e.rank = EnvInt("SLURM_PROCID", 0, 0, e.world_size - 1);
    // Slurm writes "2" or "2(x3)" (2 tasks on each of 3 nodes): the leading count is ours.
    std::string per_node;
    if (Env("SLURM_NTASKS_PER_NODE", &per_node)) {
      const int n = std::atoi(per_node.c_str());
      if (n >= 1 && n <= e.world_size) e.local_world_size = n;
    }
  }
  e.local_rank = e.rank % e.local_world_size;
  if (Env("LOCAL_RANK", &v)) {
    e.local_rank = EnvInt("LOCAL_RANK", 0, 0, e.world_size - 1);
  } else if (Env("SLURM_LOCALID", &v) && !std::getenv("WORLD_SIZE")) {
    e.local_rank = EnvInt("SLURM_LOCALID", 0, 0, e.world_size - 1);
  }
  if (Env("MASTER_ADDR", &v)) e.master_addr = v;
  e.master_port = EnvInt("MASTER_PORT", 29500, 1, 65535);
  // All processes on this machine when rank 0 is local and nobody said otherwise (the default
  // thread count divides the cores by it).
  if (!std::getenv("LOCAL_WORLD_SIZE") && !std::getenv("SLURM_NTASKS_PER_NODE") &&
      (e.master_addr == "127.0.0.1" || e.master_addr == "localhost")) {
    e.local_world_size = e.world_size;
    if (!std::getenv("LOCAL_RANK") && !std::getenv("SLURM_LOCALID")) e.local_rank = e.rank;
  }
  e.timeout_s = EnvInt("FLOWANYTHING_DIST_TIMEOUT", 3600, 10, 7 * 24 * 3600);
  if (e.world_size > 1 && !std::getenv("MASTER_ADDR"))
    throw Error("data-parallel run (" + std::to_string(e.world_size) +
                " processes): set MASTER_ADDR and MASTER_PORT to rank 0's address (see docs/training.md)");
  return e;
}

struct DataParallelGroup::Impl {
  c10::intrusive_ptr<c10d::TCPStore> store;
#if defined(FA_WITH_GLOO)
  c10::intrusive_ptr<c10d::ProcessGroupGloo> gloo;
#endif
#if defined(FA_WITH_NCCL)
  c10::intrusive_ptr<c10d::ProcessGroupNCCL> nccl;
#endif
  torch::Device device = torch::kCPU;  // where the collectives' tensors live

  // `f(group)` on the group in use (the c10d classes share these calls, not a base class in
  // every LibTorch version: 1.13 c10d::ProcessGroup, 2.x c10d::Backend).
  template <typename F>
  void With(F&& f) {
#if defined(FA_WITH_NCCL)
    if (nccl) return f(*nccl);
#endif
#if defined(FA_WITH_GLOO)
    f(*gloo);
#endif
  }
  // Runs `op` on tensors on the group's device (copies there and back when needed).
  template <typename Op>
  void OnDevice(torch::Tensor& t, Op&& op) {
    if (t.device() == device) return op(t);
    torch::Tensor there = t.to(device);
    op(there);
    t.copy_(there);
  }
};

DataParallelGroup::DataParallelGroup(const DistributedEnv& env, const torch::Device& device)
    : env_(env), impl_(new Impl) {
#if !defined(FA_WITH_NCCL)
  if (device.is_cuda())
    throw Error("data-parallel training on " + device.str() +
                ": this build has no NCCL (build against a CUDA LibTorch; docs/training.md)");
#endif
#if !defined(FA_WITH_GLOO)
  if (!device.is_cuda())
    throw Error("data-parallel training on the CPU: this build has no Gloo (its headers were not found; docs/training.md)");
#endif
  impl_->device = device;
  const std::chrono::milliseconds timeout(static_cast<int64_t>(env.timeout_s) * 1000);
  const std::string where = env.master_addr + ":" + std::to_string(env.master_port);
  try {
    c10d::TCPStoreOptions so;
    so.port = static_cast<uint16_t>(env.master_port);
    so.isServer = env.rank == 0;
    so.numWorkers = env.world_size;
    so.waitWorkers = true;
    so.timeout = timeout;
    impl_->store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
#if defined(FA_WITH_NCCL)
    if (device.is_cuda()) {
      c10::cuda::set_device(device.index());
      auto options = c10d::ProcessGroupNCCL::Options::create();
      options->timeout = timeout;
      impl_->nccl = c10::make_intrusive<c10d::ProcessGroupNCCL>(impl_->store, env.rank, env.world_size, options);
      return;
    }
#endif
#if defined(FA_WITH_GLOO)
    auto options = c10d::ProcessGroupGloo::Options::create(timeout);
    std::string ifname;
    if (Env("GLOO_SOCKET_IFNAME", &ifname)) {
      options->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
    } else if (env.master_addr == "127.0.0.1" || env.master_addr == "localhost") {
      options->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    } else {
      options->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    }
    impl_->gloo = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, env.rank, env.world_size, options);
#endif
  } catch (const std::exception& ex) {
    throw Error("data-parallel rendezvous at " + where + " (rank " + std::to_string(env.rank) + " of " +
                std::to_string(env.world_size) + ") failed: " + FirstLine(ex.what()));
  }
}

DataParallelGroup::~DataParallelGroup() = default;

void DataParallelGroup::AllreduceSum(torch::Tensor& flat) {
  impl_->OnDevice(flat, [&](torch::Tensor& x) {
    std::vector<torch::Tensor> t{x};
    impl_->With([&](auto& g) { g.allreduce(t)->wait(); });
  });
}

void DataParallelGroup::Broadcast(std::vector<torch::Tensor>& tensors) {
  for (auto& t : tensors) {
    impl_->OnDevice(t, [&](torch::Tensor& x) {
      std::vector<torch::Tensor> one{x};
      impl_->With([&](auto& g) { g.broadcast(one)->wait(); });
    });
  }
}

void DataParallelGroup::Barrier() {
  impl_->With([&](auto& g) { g.barrier()->wait(); });
}

void OnAllRanks(DataParallelGroup* group, const char* what, const std::function<void()>& f) {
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

StepFigures AverageGradients(DataParallelGroup& group, const std::vector<torch::Tensor>& params,
                             const StepFigures& mine) {
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> parts;
  const torch::Device device = params.empty() ? torch::Device(torch::kCPU) : params.front().device();
  for (const auto& p : params)
    parts.push_back(p.grad().defined() ? p.grad().reshape(-1) : torch::zeros({p.numel()}, p.options()));
  parts.push_back(torch::tensor({mine.loss, mine.epe, mine.px1, mine.px3, mine.px5, static_cast<double>(mine.skipped),
                                 mine.stop ? 1.0 : 0.0},
                                torch::kDouble)
                      .to(torch::kFloat)
                      .to(device));
  torch::Tensor flat = torch::cat(parts);
  group.AllreduceSum(flat);
  const int64_t ngrad = flat.numel() - 7;
  const int w = group.world_size();
  flat.narrow(0, 0, ngrad).div_(w);
  int64_t off = 0;
  for (const auto& p : params) {
    const int64_t n = p.numel();
    // (A parameter without a gradient on this rank gets the average: none do in these models.)
    if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
    p.mutable_grad().copy_(flat.narrow(0, off, n).view_as(p));
    off += n;
  }
  const auto stats = flat.narrow(0, ngrad, 7).to(torch::kCPU, torch::kDouble);  // one device sync, not 7
  StepFigures all;
  all.loss = stats[0].item<double>() / w;
  all.epe = stats[1].item<double>() / w;
  all.px1 = stats[2].item<double>() / w;
  all.px3 = stats[3].item<double>() / w;
  all.px5 = stats[4].item<double>() / w;
  all.skipped = static_cast<int64_t>(stats[5].item<double>() + 0.5);
  all.stop = stats[6].item<double>() > 0;
  return all;
}

void AgreeOnStart(DataParallelGroup& group, int64_t start, const std::string& where) {
  torch::Tensor steps = torch::tensor({static_cast<double>(start)}, torch::kDouble);
  group.AllreduceSum(steps);
  if (steps.item<double>() != static_cast<double>(start) * group.world_size())
    throw Error("the processes found different checkpoints in " + where + " (this one: step " + std::to_string(start) +
                "); the run folder must be shared by all machines");
}

void BroadcastInitialWeights(DataParallelGroup& group, std::vector<torch::Tensor> tensors) {
  torch::NoGradGuard ng;
  group.Broadcast(tensors);
}

}  // namespace fa
