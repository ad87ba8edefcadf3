#pragma once
// ParallelFor over an index range on a fixed number of threads. Work is handed out in chunks
// through an atomic counter, so results never depend on the thread count as long as each index
// writes only its own output.
#include <functional>

namespace fa {

// The number of threads the library uses; 0 means all hardware threads.
void SetNumThreads(int n);
int NumThreads();

// Calls body(begin, end) for consecutive chunks of [0, count), on up to NumThreads() threads.
void ParallelFor(int count, int chunk, const std::function<void(int, int)>& body);

}  // namespace fa
