// Data-parallel training across processes and machines on PyTorch's own c10d ProcessGroupGloo
// (libtorch-dev 1.13; headers from libgloo-dev). The rendezvous is what torchrun and Slurm set:
//   MASTER_ADDR, MASTER_PORT, RANK, WORLD_SIZE       (torchrun, or by hand)
//   SLURM_PROCID, SLURM_NTASKS (+ MASTER_ADDR/PORT)  (srun; see docs/training.md)
//   LOCAL_WORLD_SIZE / SLURM_NTASKS_PER_NODE          processes on this machine
// Without WORLD_SIZE / SLURM_NTASKS (or with 1) the run is one process and nothing is opened.
// GLOO_SOCKET_IFNAME picks the network interface, as in PyTorch. A CUDA build would put
// ProcessGroupNCCL behind the same class (same c10d API).
#pragma once

#include <torch/types.h>

#include <memory>
#include <string>
#include <vector>

namespace fa {

struct DistributedEnv {
  int rank = 0, world_size = 1, local_world_size = 1;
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
  // Connects all ranks (blocks until every rank has joined, up to env.timeout_s).
  explicit DataParallelGroup(const DistributedEnv& env);
  ~DataParallelGroup();
  int rank() const { return env_.rank; }
  int world_size() const { return env_.world_size; }
  // Sums `flat` (one contiguous float tensor) over all ranks in place: the one collective per step.
  void AllreduceSum(torch::Tensor& flat);
  // Copies rank 0's tensors into every rank's (initial weights).
  void Broadcast(std::vector<torch::Tensor>& tensors);
  void Barrier();

 private:
  struct Impl;
  DistributedEnv env_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fa
