#pragma once
// How the process keeps the host memory that tensors free.
//
// A forward pass allocates and frees blocks of tens to hundreds of MB: the correlation volume
// (198 MB for RAFT at 440x1024), convolution outputs, the lookups. glibc serves every block above
// its mmap threshold (which it never raises past 32 MiB) with a fresh mapping and unmaps it when the
// block is freed, so each pass page-faults its whole working set in again, zero-filled by the
// kernel: 1.27 million faults and about 40 % of a RAFT 440x1024 pass on 1 thread (docs/performance.md,
// "Memory: freed blocks kept for reuse"). The official PyTorch code pays the same.
//
// The policy: no block is served by its own mapping (glibc M_MMAP_MAX = 0: the heaps grow instead)
// and the heap is never trimmed (M_TRIM_THRESHOLD: the largest value), so a freed block is reused
// by the next allocation of its size without faults. The price is that the resident size stays at
// its peak between passes and grows by the heap's fragmentation (measured: +12 % peak for RAFT at
// 440x1024). Process-wide; set once, on the first call, by Estimate() and the trainer. Without
// glibc it does nothing.

namespace fa::nets {

// Applies the policy above (idempotent, thread-safe). Returns true when it is in force.
bool KeepFreedMemoryForReuse();

}  // namespace fa::nets
