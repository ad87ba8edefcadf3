#pragma once
// Progress of a long run on stderr: a redrawn bar with rate and ETA on a terminal, a plain line
// every 10 s otherwise (logs), nothing when quiet. Thread-safe; owned by the caller (the CLI),
// and passed to the library as a callback, so library code never prints.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>

namespace fa {

class ProgressBar {
 public:
  // unit: what is counted ("pairs").
  ProgressBar(long total, std::string unit, bool quiet);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;
  void Add(long n = 1) { done_ += n; }
  void SetTotal(long total) { total_ = total; }
  // Prints the final state and stops redrawing.
  void Finish();

 private:
  void Loop();
  void Print(bool last);
  std::atomic<long> total_;
  std::string unit_;
  bool quiet_, tty_;
  std::chrono::steady_clock::time_point t0_;
  std::atomic<long> done_{0};
  std::mutex m_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace fa
