// How many threads a network's compute should use on a machine shared with other processes.
//
// LibTorch's OpenMP threads (libgomp) spin while they wait for one another. Alone on the machine
// that is the fastest way to run (a passive wait makes a RAFT-small training run 30 % slower here);
// beside another busy process it is a collapse: two 2-thread `train` runs on 2 cores take 11x as
// long as one alone (docs/performance.md, "Several processes on one machine"). So we keep libgomp's
// spinning and make the thread counts add up to the cores instead: between two units of work (a
// training step, a pair) ThreadShare reads how many tasks outside this process are running and
// gives the compute the cores they leave, at least 1 and at most what was asked for. With one
// thread there is no team and nothing spins. Two of our processes side by side settle on one
// thread each.
//
// The reading is the machine's: /proc/stat's procs_running (every runnable task) less this
// process's own running threads (/proc/self/task), against the online CPUs. In a container pinned
// to a few cores of a busy host it therefore sees the host, not its cores, and (with more CPUs
// online than asked for) leaves the count as asked. Without /proc it leaves it as asked, and so
// it does with FLOWANYTHING_FIXED_THREADS set (to anything).
#pragma once

#include <mutex>
#include <optional>

namespace fa::nets {

// One reading of the machine.
struct CpuReading {
  int online_cpus = 0;      // sysconf(_SC_NPROCESSORS_ONLN)
  int running_total = 0;    // /proc/stat procs_running (this process's running threads included)
  int running_ours = 0;     // this process's threads in state R
};

// The machine now; nullopt where /proc cannot be read.
std::optional<CpuReading> ReadCpus();

// The threads the cores leave: online_cpus - (running_total - running_ours), within [1, asked].
int ThreadsLeft(int asked, const CpuReading& r);

// ThreadsLeft over successive readings: a lower count is taken at once (a spinning team beside a
// busy process loses many times what one thread less costs), a higher one once two readings in a
// row give it. Thread-safe.
class ThreadShare {
 public:
  explicit ThreadShare(int asked);
  // Reads the machine and returns the count to use from now on. `reading`: a given reading instead
  // (tests); without one and without /proc, the count stays.
  int Update(const std::optional<CpuReading>& reading = std::nullopt);
  int threads() const;

 private:
  const int asked_;
  const bool fixed_;  // FLOWANYTHING_FIXED_THREADS
  mutable std::mutex mutex_;
  int current_, pending_ = -1;
};

}  // namespace fa::nets
