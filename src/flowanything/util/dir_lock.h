#pragma once
// An exclusive lock on an output folder for the whole of a run: flock(2) on DIR/.flowanything.lock,
// which holds the owner's pid. A second run into the same folder is refused at once, naming the
// pid that holds it. The kernel releases a flock when its process dies, so the lock file of a
// killed run is simply locked again (its stale pid is overwritten). A run that ends removes the
// file (while holding the lock; a waiting locker checks that its file is still the one at the path).
#include <string>

namespace fa {

class DirLock {
 public:
  // Locks `dir` (which must exist); throws fa::Error "DIR: in use by another flowanything run (pid
  // N holds DIR/.flowanything.lock)" when another process holds it. `what` names the run in errors.
  explicit DirLock(const std::string& dir, const std::string& what = "flowanything run");
  ~DirLock();
  DirLock(const DirLock&) = delete;
  DirLock& operator=(const DirLock&) = delete;
  static std::string LockPath(const std::string& dir) { return dir + "/" + kFileName; }
  static constexpr const char* kFileName = ".flowanything.lock";

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace fa
