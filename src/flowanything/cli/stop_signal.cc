#include "flowanything/cli/stop_signal.h"

#include <atomic>
#include <csignal>

namespace fa {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void OnStopSignal(int) { g_stop = true; }

}  // namespace

void InstallStopHandlers() {
  g_stop = false;
  std::signal(SIGINT, OnStopSignal);
  std::signal(SIGTERM, OnStopSignal);
}

bool StopRequested() { return g_stop; }

}  // namespace fa
