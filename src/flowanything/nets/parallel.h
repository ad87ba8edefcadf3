// The threads of this library's own loops (at::parallel_for: the correlation lookups, corr.cc).
//
// at::parallel_for is a header template: a file compiled without OpenMP runs the whole range on
// the calling thread, whatever torch::set_num_threads says. fa_nets is compiled with OpenMP
// against LibTorch's runtime (CMakeLists.txt); this tells whether that holds.
#pragma once

#include <cstdint>

namespace fa::nets {

// How many distinct threads at::parallel_for, compiled as this library's loops are, spreads n
// items over (grain 1): min(n, torch::get_num_threads()) in a build with OpenMP, else 1.
int ParallelForThreads(int64_t n);

}  // namespace fa::nets
