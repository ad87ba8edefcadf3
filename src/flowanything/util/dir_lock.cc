#include "flowanything/util/dir_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "flowanything/util/error.h"

namespace fa {

DirLock::DirLock(const std::string& dir, const std::string& what) : path_(LockPath(dir)) {
  const std::string& path = path_;
  for (int attempt = 0;; ++attempt) {
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd_ < 0) throw FileError(path, std::string("cannot create the folder's lock file: ") + std::strerror(errno));
    int rc;
    do {
      rc = ::flock(fd_, LOCK_EX | LOCK_NB);
    } while (rc != 0 && errno == EINTR);
    if (rc != 0) {
      const int e = errno;
      std::string holder;
      if (e == EWOULDBLOCK) {
        char buf[32] = {};
        const ssize_t n = ::pread(fd_, buf, sizeof buf - 1, 0);
        for (ssize_t i = 0; i < n && buf[i] >= '0' && buf[i] <= '9'; ++i) holder += buf[i];
      }
      ::close(fd_);
      fd_ = -1;
      if (e != EWOULDBLOCK) throw FileError(path, std::string("cannot lock: ") + std::strerror(e));
      throw FileError(dir, "in use by another " + what + " (pid " + (holder.empty() ? std::string("unknown") : holder) +
                               " holds " + path + "); wait for it to finish or stop it");
    }
    // The holder removes the file when it finishes: a lock taken on a file that has meanwhile been
    // removed (or replaced) locks nothing, so try again on the file now at the path.
    struct stat held, now;
    if (::fstat(fd_, &held) == 0 && ::stat(path.c_str(), &now) == 0 && held.st_dev == now.st_dev && held.st_ino == now.st_ino)
      break;
    ::close(fd_);
    fd_ = -1;
    if (attempt >= 100) throw FileError(path, "cannot lock: the lock file keeps changing");
  }
  // Ours now: the pid of a dead holder (a killed run; the kernel dropped its lock) is replaced.
  const std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
    // The lock holds without the pid; errors then say "pid unknown".
  }
}

DirLock::~DirLock() {
  if (fd_ >= 0) {
    // Removed while still locked (a finished run leaves no lock file); see the retry above.
    ::unlink(path_.c_str());
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
}

}  // namespace fa
