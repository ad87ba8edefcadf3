#pragma once
// ParallelFor over an index range on a fixed number of threads. Work is handed out in chunks
// through an atomic counter, so results never depend on the thread count as long as each index
// writes only its own output.
#include <functional>
#include <thread>
#include <vector>

namespace fa {

// The number of threads the library uses; 0 means all hardware threads.
void SetNumThreads(int n);
int NumThreads();

// Within its scope, ParallelFor on this thread uses `n` threads (a dataset worker sets 1 so that
// W workers use W cores, not W x cores).
class ScopedThreadCount {
 public:
  explicit ScopedThreadCount(int n);
  ~ScopedThreadCount();
  ScopedThreadCount(const ScopedThreadCount&) = delete;
  ScopedThreadCount& operator=(const ScopedThreadCount&) = delete;

 private:
  int previous_;
};

// Keeps freed memory in the process for reuse instead of handing large blocks back to the kernel:
// a pair allocates tens of MB of planes and images, and re-faulting those pages costs more than
// the rendering itself (40% of a 640x480 pair on a 2-core VM). Call once at program start.
void ConfigureAllocatorForThroughput();

// Starts up to `n` threads running `fn` (fewer when the process has no thread to spare: address-
// space or thread limits); the caller joins them. The one place threads are started.
std::vector<std::thread> StartThreads(int n, const std::function<void()>& fn);

// Runs `worker` on `n` threads, the calling thread being one of them (fewer when threads cannot be
// started), and returns when all have returned. `worker` must not throw (catch inside).
void RunWorkers(int n, const std::function<void()>& worker);

// Calls body(begin, end) for consecutive chunks of [0, count), on up to NumThreads() threads.
void ParallelFor(int count, int chunk, const std::function<void(int, int)>& body);

}  // namespace fa
