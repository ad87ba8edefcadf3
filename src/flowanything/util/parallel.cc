#include "flowanything/util/parallel.h"

#include <malloc.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <limits>
#include <mutex>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {
namespace {
int g_num_threads = 0;
thread_local int t_num_threads = 0;  // 0: use the global count
}  // namespace

ScopedThreadCount::ScopedThreadCount(int n) : previous_(t_num_threads) { t_num_threads = std::max(1, n); }
ScopedThreadCount::~ScopedThreadCount() { t_num_threads = previous_; }

void SetNumThreads(int n) {
  g_num_threads = std::max(0, n);
  // OpenCV's own pool would otherwise run beside ours and oversubscribe the cores.
  cv::setNumThreads(1);
}

int NumThreads() {
  if (t_num_threads > 0) return t_num_threads;
  if (g_num_threads > 0) return g_num_threads;
  return std::max(1u, std::thread::hardware_concurrency());
}

void ConfigureAllocatorForThroughput() {
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
}

std::vector<std::thread> StartThreads(int n, const std::function<void()>& fn) {
  std::vector<std::thread> threads;
  threads.reserve(static_cast<size_t>(std::max(0, n)));
  for (int i = 0; i < n; ++i) {
    try {
      threads.emplace_back(fn);
    } catch (const std::exception&) {  // no thread to spare (address-space or process limit): fewer threads
      break;
    }
  }
  return threads;
}

void RunWorkers(int n, const std::function<void()>& worker) {
  std::vector<std::thread> others = StartThreads(n - 1, worker);
  worker();
  for (auto& t : others) t.join();
}

void ParallelFor(int count, int chunk, const std::function<void(int, int)>& body) {
  if (count <= 0) return;
  chunk = std::max(1, chunk);
  const int chunks = (count + chunk - 1) / chunk;
  const int threads = std::min(NumThreads(), chunks);
  if (threads <= 1) {
    body(0, count);
    return;
  }
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto worker = [&] {
    try {
      for (int c = next++; c < chunks; c = next++) {
        body(c * chunk, std::min(count, (c + 1) * chunk));
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
    }
  };
  RunWorkers(threads, worker);
  if (error) std::rethrow_exception(error);
}

}  // namespace fa
