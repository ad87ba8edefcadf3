// This library's own parallel loops (at::parallel_for: the correlation lookups, corr.cc; the
// one-dimensional Winograd convolutions, winograd_1d.cc): the threads they run on, and the scratch
// each thread writes.
//
// at::parallel_for is a header template: a file compiled without OpenMP runs the whole range on
// the calling thread, whatever torch::set_num_threads says. fa_nets is compiled with OpenMP
// against LibTorch's runtime (CMakeLists.txt); ParallelForThreads tells whether that holds.
//
// Two threads' small heap buffers (a std::vector each) can sit in one cache line; every write by
// one then takes the line from the other. Measured on the 1x5 Winograd input transform at 2 threads:
// 4x slower per thread than alone, and in some runs only (it depends on where malloc put them).
// LineScratch pads its values by a cache line on both sides, so that no line holding them holds
// anything else.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace fa::nets {

// How many distinct threads at::parallel_for, compiled as this library's loops are, spreads n
// items over (grain 1): min(n, torch::get_num_threads()) in a build with OpenMP, else 1.
int ParallelForThreads(int64_t n);

// n values of T for one thread's use, sharing no cache line with any other allocation.
template <typename T>
class LineScratch {
 public:
  explicit LineScratch(size_t n = 0) { assign(n, T()); }
  void assign(size_t n, const T& value) {
    n_ = n;
    storage_.assign(n + 2 * kPad, value);
  }
  T* data() { return storage_.data() + kPad; }
  const T* data() const { return storage_.data() + kPad; }
  T& operator[](size_t i) { return storage_[kPad + i]; }
  const T& operator[](size_t i) const { return storage_[kPad + i]; }
  size_t size() const { return n_; }

 private:
  static constexpr size_t kLine = 64;  // bytes (x86-64, and most ARM cores' L1)
  static constexpr size_t kPad = (kLine + sizeof(T) - 1) / sizeof(T);
  std::vector<T> storage_;
  size_t n_ = 0;
};

}  // namespace fa::nets
