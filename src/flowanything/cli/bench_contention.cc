#include "flowanything/cli/bench_contention.h"

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <thread>

#include "flowanything/util/error.h"
#include "flowanything/util/openmp_wait.h"

namespace fa {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// "SPIN=N": N digits, else empty.
std::string SpinCountOf(const std::string& policy) {
  const std::string prefix = "SPIN=";
  if (policy.rfind(prefix, 0) != 0 || policy.size() == prefix.size() || policy.size() > prefix.size() + 12) return "";
  const std::string n = policy.substr(prefix.size());
  return n.find_first_not_of("0123456789") == std::string::npos ? n : "";
}

// Sets the child's wait: "default" leaves the executable's own choice (train: PASSIVE; flow:
// libgomp's spin with the cores other processes leave, nets/thread_share.h); "fixed" is that
// spin with the threads as asked (FLOWANYTHING_FIXED_THREADS); PASSIVE and ACTIVE set
// OMP_WAIT_POLICY, SPIN=N GOMP_SPINCOUNT=N (libgomp honours it when OMP_WAIT_POLICY is unset:
// idle threads spin N times, then sleep), each with the threads as asked.
void SetWait(const std::string& policy) {
  ::unsetenv(kOpenMpWaitVariable);
  ::unsetenv("GOMP_SPINCOUNT");
  ::unsetenv("FLOWANYTHING_FIXED_THREADS");
  if (policy == "default") return;
  ::setenv("FLOWANYTHING_FIXED_THREADS", "1", 1);
  const std::string spins = SpinCountOf(policy);
  if (!spins.empty()) {
    ::setenv("GOMP_SPINCOUNT", spins.c_str(), 1);
  } else if (policy == "fixed") {
    ::setenv("GOMP_SPINCOUNT", "300000", 1);  // libgomp's default, and a choice: train does not re-exec
  } else {
    ::setenv(kOpenMpWaitVariable, policy.c_str(), 1);
  }
}

// Starts /proc/self/exe with `args` and the wait `policy` (SetWait); stdout and stderr go to `log`.
pid_t Spawn(const std::vector<std::string>& args, const std::string& policy, const fs::path& log) {
  std::fflush(stdout);
  const pid_t pid = ::fork();
  if (pid < 0) throw Error("bench --contention: cannot start a process");
  if (pid > 0) return pid;
  SetWait(policy);
  if (std::freopen(log.c_str(), "w", stdout) == nullptr || ::dup2(::fileno(stdout), 2) < 0) _exit(126);
  std::vector<char*> argv;
  std::string self = "flowanything";
  argv.push_back(self.data());
  std::vector<std::string> copy = args;
  for (std::string& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  ::execv("/proc/self/exe", argv.data());
  _exit(127);
}

void Wait(pid_t pid, const fs::path& log) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::ifstream in(log);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    throw Error("bench --contention: a job failed (" + log.string() + "):\n" + text);
  }
}

// Wall seconds of `copies` copies of a job started at once (until the last one ends).
double Time(const std::vector<std::vector<std::string>>& copies, const std::string& policy, const fs::path& dir) {
  const auto t0 = Clock::now();
  std::vector<pid_t> pids;
  std::exception_ptr failure;
  for (size_t i = 0; i < copies.size() && !failure; ++i) {
    try {
      pids.push_back(Spawn(copies[i], policy, dir / ("log" + std::to_string(i))));
    } catch (...) {
      failure = std::current_exception();
    }
  }
  // Every child is reaped before anything is thrown: none is left writing into the folder.
  for (size_t i = 0; i < pids.size(); ++i) {
    try {
      Wait(pids[i], dir / ("log" + std::to_string(i)));
    } catch (...) {
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::vector<std::string> TrainJob(const fs::path& dir, int threads, int copy) {
  return {"train", "--model", "raft-small", "--data", (dir / "data").string(), "--batch", "2", "--crop", "128,160",
          "--threads", std::to_string(threads), "--steps", "30", "--checkpoint-every", "1000000",
          "--out", (dir / ("run" + std::to_string(copy))).string(), "-q"};
}

std::vector<std::string> FlowJob(const fs::path& dir, int threads, int copy) {
  return {"flow", "--list", (dir / "pairs.txt").string(), "--model", "raft-small", "--weights",
          (dir / "weights" / "final.pth").string(), "--threads", std::to_string(threads),
          "--out", (dir / ("flow" + std::to_string(copy))).string(), "-q"};
}

// The data both jobs read: 8 pairs of the built-in scene, a list of them, and RAFT-small weights
// from a one-step run.
void Prepare(const fs::path& dir) {
  Time({{"generate", "--out", (dir / "data").string(), "--pairs-per-image", "8", "-q"}}, "", dir);
  std::ofstream list(dir / "pairs.txt");
  for (const auto& e : fs::directory_iterator(dir / "data"))
    if (fs::exists(e.path() / "img1.png")) list << (e.path() / "img1.png").string() << " " << (e.path() / "img2.png").string() << "\n";
  list.close();
  Time({{"train", "--model", "raft-small", "--data", (dir / "data").string(), "--batch", "1", "--crop", "128,160",
         "--steps", "1", "--out", (dir / "weights").string(), "-q"}},
       "", dir);
}

void Clear(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("run", 0) == 0 || name.rfind("flow", 0) == 0) fs::remove_all(e.path());
  }
}

}  // namespace

void ContentionBenchOptions::Check() const {
  for (const std::string& j : jobs)
    if (j != "train" && j != "flow") throw Error("bench --contention: unknown job '" + j + "' (train, flow)");
  for (const std::string& p : policies)
    if (p != "default" && p != "fixed" && p != "PASSIVE" && p != "ACTIVE" && SpinCountOf(p).empty())
      throw Error("bench --contention: unknown wait policy '" + p + "' (default, fixed, PASSIVE, ACTIVE, SPIN=N)");
  if (threads < 1) throw Error("bench --contention: threads must be >= 1");
  if (jobs.empty() || policies.empty()) throw Error("bench --contention: nothing to run");
}

int RunContentionBench(const ContentionBenchOptions& o) {
  o.Check();
  const fs::path dir = fs::temp_directory_path() / ("flowanything-contention-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  struct Cleanup {
    fs::path dir;
    ~Cleanup() {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  } cleanup{dir};
  Prepare(dir);
  std::printf("two copies of one job at once against one alone: %d LibTorch threads each, %u hardware threads\n",
              o.threads, std::thread::hardware_concurrency());
  std::printf("%-6s %-15s %8s %15s %7s\n", "job", "wait", "alone_s", "two_at_once_s", "ratio");
  for (const std::string& job : o.jobs)
    for (const std::string& policy : o.policies) {
      const auto make = job == "train" ? TrainJob : FlowJob;
      Clear(dir);
      const double alone = Time({make(dir, o.threads, 0)}, policy, dir);
      Clear(dir);
      const double two = Time({make(dir, o.threads, 1), make(dir, o.threads, 2)}, policy, dir);
      std::printf("%-6s %-15s %8.2f %15.2f %7.2f\n", job.c_str(), policy.c_str(), alone, two, two / alone);
      std::fflush(stdout);
    }
  std::printf("(default: train waits with OMP_WAIT_POLICY=%s; flow keeps libgomp's spin and takes the cores other "
              "processes leave; fixed: libgomp's spin, threads as asked)\n",
              kOpenMpDefaultWait);
  return 0;
}

}  // namespace fa
