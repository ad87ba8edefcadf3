#include "flowanything/nets/thread_share.h"

#include <dirent.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <string>

namespace fa::nets {
namespace {

// The state letter of /proc/self/task/TID/stat: after the last ')' (the name may hold any bytes).
char TaskState(const char* tid) {
  const std::string path = std::string("/proc/self/task/") + tid + "/stat";
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return '?';
  const size_t close = line.rfind(')');
  return close != std::string::npos && close + 2 < line.size() ? line[close + 2] : '?';
}

}  // namespace

std::optional<CpuReading> ReadCpus() {
  CpuReading r;
  r.online_cpus = static_cast<int>(::sysconf(_SC_NPROCESSORS_ONLN));
  std::ifstream stat("/proc/stat");
  std::string key;
  bool found = false;
  while (stat >> key) {
    if (key == "procs_running") {
      found = static_cast<bool>(stat >> r.running_total);
      break;
    }
    stat.ignore(1 << 20, '\n');
  }
  if (!found || r.online_cpus < 1) return std::nullopt;
  DIR* dir = ::opendir("/proc/self/task");
  if (dir == nullptr) return std::nullopt;
  while (const dirent* e = ::readdir(dir)) {
    if (e->d_name[0] != '.' && TaskState(e->d_name) == 'R') ++r.running_ours;
  }
  ::closedir(dir);
  return r;
}

int ThreadsLeft(int asked, const CpuReading& r) {
  const int others = std::max(0, r.running_total - r.running_ours);
  return std::clamp(r.online_cpus - others, 1, std::max(1, asked));
}

ThreadShare::ThreadShare(int asked)
    : asked_(std::max(1, asked)), fixed_(std::getenv("FLOWANYTHING_FIXED_THREADS") != nullptr), current_(asked_) {}

int ThreadShare::Update(const std::optional<CpuReading>& reading) {
  if (fixed_ && !reading) return asked_;
  const std::optional<CpuReading> r = reading ? reading : ReadCpus();
  std::lock_guard<std::mutex> lock(mutex_);
  if (!r) return current_;
  const int wanted = ThreadsLeft(asked_, *r);
  if (wanted < current_ || wanted == pending_) {  // fewer at once; more once two readings agree
    current_ = wanted;
    pending_ = -1;
  } else {
    pending_ = wanted == current_ ? -1 : wanted;
  }
  return current_;
}

int ThreadShare::threads() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return current_;
}

}  // namespace fa::nets
