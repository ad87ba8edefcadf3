#include "flowanything/nets/memory_policy.h"

#include <climits>
#include <mutex>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace fa::nets {

bool KeepFreedMemoryForReuse() {
#if defined(__GLIBC__)
  static const bool applied = [] {
    // Order matters little; both must hold. mallopt returns 1 on success.
    const bool no_mmap = ::mallopt(M_MMAP_MAX, 0) == 1;
    const bool no_trim = ::mallopt(M_TRIM_THRESHOLD, INT_MAX) == 1;
    return no_mmap && no_trim;
  }();
  return applied;
#else
  return false;
#endif
}

}  // namespace fa::nets
