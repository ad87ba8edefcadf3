#pragma once
// `bench --contention`: how much two copies of the same job slow each other down on this machine,
// under each OpenMP wait policy (util/openmp_wait.h, nets/thread_share.h). Each job runs alone, then two copies at once,
// as child processes of this executable; the figures are wall seconds.
#include <string>
#include <vector>

namespace fa {

struct ContentionBenchOptions {
  std::vector<std::string> jobs = {"train", "flow"};  // train: RAFT-small, batch 2, 128x160, 30 steps;
                                                      // flow: RAFT-small on 8 pairs of the demo scene
  int threads = 2;                                    // LibTorch threads of each process
  // The children's waits (bench_contention.cc, SetWait): default (the executable's own), fixed,
  // PASSIVE, ACTIVE, SPIN=N.
  std::vector<std::string> policies = {"default", "fixed", "PASSIVE"};
  void Check() const;
};

// Prints one row per job and policy; returns 0. Throws fa::Error when a child fails.
int RunContentionBench(const ContentionBenchOptions& options);

}  // namespace fa
