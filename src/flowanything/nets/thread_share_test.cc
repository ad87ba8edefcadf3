#include "flowanything/nets/thread_share.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>
#include <vector>

namespace fa::nets {
namespace {

TEST(ThreadShare, TheCoresOthersLeaveWithinOneAndTheAskedCount) {
  EXPECT_EQ(ThreadsLeft(2, {2, 2, 2}), 2);   // alone: our two threads running
  EXPECT_EQ(ThreadsLeft(2, {2, 3, 1}), 1);   // another process's two threads
  EXPECT_EQ(ThreadsLeft(2, {2, 9, 1}), 1);   // never fewer than one
  EXPECT_EQ(ThreadsLeft(4, {16, 5, 2}), 4);  // never more than asked
  EXPECT_EQ(ThreadsLeft(8, {16, 11, 1}), 6);
  EXPECT_EQ(ThreadsLeft(2, {2, 1, 3}), 2);   // a reading taken between two states of ours
  EXPECT_EQ(ThreadsLeft(0, {2, 0, 0}), 1);
}

// Fewer threads at once, more only after two readings in a row agree.
TEST(ThreadShare, FewerAtOnceMoreAfterTwoAgreeingReadings) {
  ThreadShare share(2);
  EXPECT_EQ(share.threads(), 2);
  const CpuReading busy{2, 4, 1}, free{2, 1, 1};
  EXPECT_EQ(share.Update(busy), 1);
  EXPECT_EQ(share.Update(free), 1);
  EXPECT_EQ(share.Update(busy), 1);
  EXPECT_EQ(share.Update(free), 1);
  EXPECT_EQ(share.Update(free), 2);
  EXPECT_EQ(share.Update(free), 2);
  EXPECT_EQ(share.Update(busy), 1);
  EXPECT_EQ(share.threads(), 1);
}

// On this machine: with as many busy processes as CPUs beside us, the reading leaves one thread.
TEST(ThreadShare, BusyProcessesBesideUsLeaveOneThread) {
  const std::optional<CpuReading> idle = ReadCpus();
  if (!idle) GTEST_SKIP() << "no /proc/stat here";
  EXPECT_GE(idle->running_ours, 1) << "the reading thread itself runs";
  EXPECT_GE(idle->running_total, idle->running_ours);
  std::vector<pid_t> busy;
  for (int i = 0; i < idle->online_cpus; ++i) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      for (;;) asm volatile("");  // busy until killed
    }
    ASSERT_GT(pid, 0);
    busy.push_back(pid);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  int least = 1 << 30;
  for (int i = 0; i < 5; ++i) {  // the children run on every CPU: at least online_cpus others
    const std::optional<CpuReading> r = ReadCpus();
    ASSERT_TRUE(r);
    least = std::min(least, ThreadsLeft(idle->online_cpus, *r));
    EXPECT_GE(r->running_total - r->running_ours, idle->online_cpus - 1) << "reading " << i;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(least, 1);
  for (const pid_t pid : busy) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
  }
}

}  // namespace
}  // namespace fa::nets
