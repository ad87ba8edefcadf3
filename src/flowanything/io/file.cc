#include "flowanything/io/file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>

#include "flowanything/util/error.h"

namespace fa {
namespace {

std::string Bytes(uint64_t n) {
  if (n >= (uint64_t{1} << 30) && n % (uint64_t{1} << 30) == 0) return std::to_string(n >> 30) + " GiB";
  if (n >= (uint64_t{1} << 20) && n % (uint64_t{1} << 20) == 0) return std::to_string(n >> 20) + " MiB";
  return std::to_string(n) + " bytes";
}

constexpr size_t kPreallocateBytes = size_t(1) << 16;

struct Fd {
  int fd;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

std::vector<unsigned char> ReadFileBytes(const std::string& path, uint64_t max_bytes) {
  // O_NONBLOCK: opening a FIFO with no writer must not wait; it is cleared once the fd is known
  // to be a regular file (where it has no effect anyway).
  Fd f{::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY)};
  if (f.fd < 0) {
    const int e = errno;
    if (e == ENOENT) throw FileError(path, "no such file");
    throw FileError(path, std::string("cannot open: ") + std::strerror(e));
  }
  struct stat st;
  if (::fstat(f.fd, &st) != 0) throw FileError(path, std::string("cannot stat: ") + std::strerror(errno));
  if (S_ISDIR(st.st_mode)) throw FileError(path, "is a directory, expected a file");
  if (!S_ISREG(st.st_mode)) {
    const char* what = S_ISFIFO(st.st_mode) ? "a FIFO" : S_ISCHR(st.st_mode) ? "a character device"
                       : S_ISBLK(st.st_mode) ? "a block device" : S_ISSOCK(st.st_mode) ? "a socket" : "not a regular file";
    throw FileError(path, std::string("is ") + what + ", expected a regular file");
  }
  const uint64_t size = static_cast<uint64_t>(st.st_size);
  if (size > max_bytes)
    throw FileError(path, "file too large (" + std::to_string(size) + " bytes; the limit is " + Bytes(max_bytes) + ")");
  const int flags = ::fcntl(f.fd, F_GETFL);
  if (flags >= 0) ::fcntl(f.fd, F_SETFL, flags & ~O_NONBLOCK);
  std::vector<unsigned char> bytes;
  bytes.reserve(static_cast<size_t>(size));
  unsigned char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(f.fd, buf, sizeof buf);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw FileError(path, std::string("read error: ") + std::strerror(errno));
    }
    if (n == 0) break;
    // The file may grow while it is read: the limit holds for what is read, too.
    if (bytes.size() + static_cast<size_t>(n) > max_bytes)
      throw FileError(path, "file too large (over the limit of " + Bytes(max_bytes) + ")");
    bytes.insert(bytes.end(), buf, buf + n);
  }
  return bytes;
}

void WriteFileBytes(const std::string& path, const void* data, size_t size) {
  std::unique_ptr<FILE, int (*)(FILE*)> f(std::fopen(path.c_str(), "wb"), &std::fclose);
  if (!f) throw FileError(path, std::string("cannot write: ") + std::strerror(errno));
#if defined(__linux__)
  // The file's blocks in one request before the data: on ext4 the write then skips delayed
  // allocation's per-page reservations (2.4 MB of flow: about 1 ms less here). The size stays
  // that of what is written; a file system that cannot does without.
  if (size >= kPreallocateBytes) (void)::fallocate(::fileno(f.get()), FALLOC_FL_KEEP_SIZE, 0, static_cast<off_t>(size));
#endif
  // fwrite with a null pointer is undefined even for 0 bytes (UBSan): an empty file needs no write.
  if (size > 0 && std::fwrite(data, 1, size, f.get()) != size) throw FileError(path, "write failed (disk full?)");
  if (std::fflush(f.get()) != 0) throw FileError(path, "write failed (disk full?)");
  FILE* raw = f.release();
  if (std::fclose(raw) != 0) throw FileError(path, "write failed (disk full?)");
}

void CommitPartial(const std::string& final_path) {
  std::error_code ec;
  std::filesystem::rename(PartialPath(final_path), final_path, ec);
  if (ec) throw FileError(final_path, "cannot write (" + ec.message() + ")");
}

AtomicFile::~AtomicFile() {
  if (!pending_) return;
  std::error_code ec;
  std::filesystem::remove_all(temp_, ec);  // a folder guarded this way goes whole
}

void AtomicFile::Write(const void* data, size_t size) {
  WriteWith([&](const std::string& temp) { WriteFileBytes(temp, data, size); });
}

void AtomicFile::RethrowNamingPath(const Error& e) const {
  // The user asked for path_; the temporary's name would only puzzle them.
  const std::string what = e.what(), prefix = temp_ + ": ";
  throw FileError(path_, what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what);
}

void AtomicFile::Commit() {
  CommitPartial(path_);
  pending_ = false;
}

void WriteFileAtomically(const std::string& path, const void* data, size_t size) {
  AtomicFile f(path);
  f.Write(data, size);
  f.Commit();
}

}  // namespace fa
