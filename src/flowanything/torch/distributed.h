// Data-parallel training across processes and machines on PyTorch's own c10d ProcessGroupGloo
// (libtorch-dev 1.13; headers from libgloo-dev). The rendezvous is what torchrun and Slurm set:
//   MASTER_ADDR, MASTER_PORT, RANK, WORLD_SIZE       (torchrun, or by hand)
//   SLURM_PROCID, SLURM_NTASKS (+ MASTER_ADDR/PORT)  (srun; see docs/training.md)
//   LOCAL_WORLD_SIZE / SLURM_NTASKS_PER_NODE          processes on this machine
// Without WORLD_SIZE / SLURM_NTASKS (or with 1) the run is one process and nothing is opened.
//   LOCAL_RANK / SLURM_LOCALID                        this process's index on its machine (its GPU)
// GLOO_SOCKET_IFNAME picks the network interface, as in PyTorch. The group is ProcessGroupGloo on
// the CPU and ProcessGroupNCCL when the run's device is a GPU (builds against a CUDA LibTorch,
// compiled with FA_WITH_NCCL; NCCL_SOCKET_IFNAME etc. are NCCL's own).
#pragma once

#include <torch/types.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace fa {

struct DistributedEnv {
  int rank = 0, world_size = 1, local_world_size = 1;
  int local_rank = 0;  // LOCAL_RANK / SLURM_LOCALID, else rank % local_world_size
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  // FLOWANYTHING_DIST_TIMEOUT (s, default 3600): how long a collective waits for the slowest rank,
  // e.g. while rank 0 validates or writes a checkpoint.
  int timeout_s = 3600;
  // From the environment (above); throws fa::Error naming a variable with a bad value.
  static DistributedEnv FromEnvironment();
};

class DataParallelGroup {
 public:
  // Connects all ranks (blocks until every rank has joined, up to env.timeout_s). `device`: the
  // run's device; a CUDA device selects NCCL (fa::Error in a build without it), the CPU Gloo.
  DataParallelGroup(const DistributedEnv& env, const torch::Device& device);
  ~DataParallelGroup();
  int rank() const { return env_.rank; }
  int world_size() const { return env_.world_size; }
  // Sums `flat` (one contiguous float tensor) over all ranks in place: the one collective per step.
  // Tensors on another device than the group's go through a copy (Gloo: CPU, NCCL: the GPU).
  void AllreduceSum(torch::Tensor& flat);
  // Copies rank 0's tensors into every rank's (initial weights).
  void Broadcast(std::vector<torch::Tensor>& tensors);
  void Barrier();

 private:
  struct Impl;
  DistributedEnv env_;
  std::unique_ptr<Impl> impl_;
};

// Data-parallel agreement: runs `f` on this rank; then every rank learns whether any rank failed
// (one small allreduce), so that no rank waits in a collective for a peer that has already
// stopped: the others throw fa::Error "WHAT: another process of the run failed". Without a group
// (one process) it just runs `f`.
void OnAllRanks(DataParallelGroup* group, const char* what, const std::function<void()>& f);

// What one step reports besides its gradients; summed over the ranks with them.
struct StepFigures {
  double loss = 0, epe = 0, px1 = 0, px3 = 0, px5 = 0;  // averaged over the ranks
  int64_t skipped = 0;                                  // summed over the ranks
  bool stop = false;                                    // any rank asked to stop
};

// One collective per step: every parameter's gradient (a missing one counts as zeros) and the
// step's figures in one buffer, summed, gradients divided by the ranks. Sets the gradients and
// returns the figures of the whole step.
StepFigures AverageGradients(DataParallelGroup& group, const std::vector<torch::Tensor>& params,
                             const StepFigures& mine);

// Every rank must resume at the same step (a run folder shared by all machines); throws fa::Error
// naming `where` otherwise.
void AgreeOnStart(DataParallelGroup& group, int64_t start, const std::string& where);

// Copies rank 0's values into every rank's tensors (the initial weights: the same seed makes
// them equal already; this makes sure).
void BroadcastInitialWeights(DataParallelGroup& group, std::vector<torch::Tensor> tensors);

}  // namespace fa
