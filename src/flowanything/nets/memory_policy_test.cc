// The memory policy (memory_policy.h) is in force once Estimate() or the trainer has started, and a
// tensor freed and allocated again costs no page faults.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <torch/torch.h>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "flowanything/nets/flow_net.h"
#include "flowanything/nets/memory_policy.h"

namespace fa::nets {
namespace {

long MinorFaults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

#if defined(__GLIBC__)
TEST(MemoryPolicy, EstimateKeepsFreedBlocksForReuse) {
  torch::manual_seed(0);
  auto net = MakeFlowNet("raft-small");
  const auto img = torch::rand({1, 3, 128, 128}) * 255;
  Estimate(*net, img, img);  // applies the policy
  ASSERT_TRUE(KeepFreedMemoryForReuse());

  // A 96 MiB block is not a mapping of its own (glibc would map anything above 32 MiB).
  const size_t mapped = mallinfo2().hblkhd;
  const int64_t n = (int64_t{96} << 20) / 4;
  torch::Tensor a = torch::ones({n});
  EXPECT_EQ(mallinfo2().hblkhd, mapped);
  a = torch::Tensor();
  // Freed and allocated again: its pages are still there (24,576 pages would fault in otherwise).
  const long before = MinorFaults();
  torch::Tensor b = torch::ones({n});
  EXPECT_LT(MinorFaults() - before, 1000);
  EXPECT_EQ(b.sum().item<double>(), static_cast<double>(n));
}
#endif

}  // namespace
}  // namespace fa::nets
