#include "flowanything/io/tar_reader.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "flowanything/util/error.h"

namespace fa {
namespace {

constexpr int64_t kBlock = 512;

class Fd {
 public:
  Fd(const std::string& path, const std::string& what) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd_ < 0) throw FileError(what, std::string("cannot open: ") + std::strerror(errno));
    struct stat st {};
    if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
      ::close(fd_);
      throw FileError(what, "not a regular file");
    }
    size_ = st.st_size;
  }
  ~Fd() { ::close(fd_); }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int64_t size() const { return size_; }
  // Reads exactly n bytes at `offset`; false at end of file.
  bool Read(int64_t offset, void* dst, int64_t n) const {
    auto* p = static_cast<unsigned char*>(dst);
    while (n > 0) {
      const ssize_t got = ::pread(fd_, p, static_cast<size_t>(n), offset);
      if (got < 0 && errno == EINTR) continue;
      if (got <= 0) return false;
      p += got;
      n -= got;
      offset += got;
    }
    return true;
  }

 private:
  int fd_ = -1;
  int64_t size_ = 0;
};

// An octal (or GNU base-256) numeric header field; -1 when malformed.
int64_t Number(const unsigned char* field, int width) {
  if (field[0] & 0x80) {  // base-256: big-endian binary, top bit set
    int64_t v = field[0] & 0x3f;
    for (int i = 1; i < width; ++i) {
      if (v > (int64_t{1} << 54)) return -1;
      v = (v << 8) | field[i];
    }
    return v;
  }
  int64_t v = 0;
  int i = 0;
  while (i < width && (field[i] == ' ' || field[i] == 0)) ++i;
  for (; i < width && field[i] >= '0' && field[i] <= '7'; ++i) {
    if (v > (int64_t{1} << 60)) return -1;
    v = v * 8 + (field[i] - '0');
  }
  for (; i < width; ++i)
    if (field[i] != ' ' && field[i] != 0) return -1;
  return v;
}

bool ChecksumOk(const unsigned char* h) {
  const int64_t want = Number(h + 148, 8);
  int64_t sum = 0;
  for (int i = 0; i < kBlock; ++i) sum += (i >= 148 && i < 156) ? ' ' : h[i];
  return want == sum;
}

std::string Field(const unsigned char* p, size_t width) {
  return std::string(reinterpret_cast<const char*>(p), strnlen(reinterpret_cast<const char*>(p), width));
}

// The "path" record of a pax extended header ("LEN path=VALUE\n" records), or "".
std::string PaxPath(const std::string& data) {
  size_t pos = 0;
  while (pos < data.size()) {
    const size_t space = data.find(' ', pos);
    if (space == std::string::npos) break;
    const long len = std::strtol(data.c_str() + pos, nullptr, 10);
    if (len <= 0 || pos + static_cast<size_t>(len) > data.size()) break;
    const std::string record = data.substr(space + 1, pos + len - space - 2);  // less the '\n'
    if (record.rfind("path=", 0) == 0) return record.substr(5);
    pos += static_cast<size_t>(len);
  }
  return "";
}

}  // namespace

std::vector<TarMember> ListTar(const std::string& path) {
  const Fd fd(path, path);
  std::vector<TarMember> out;
  std::string long_name;  // from a preceding GNU 'L' or pax 'x' entry
  unsigned char h[kBlock];
  int64_t pos = 0;
  while (pos + kBlock <= fd.size()) {
    if (!fd.Read(pos, h, kBlock)) throw FileError(path, "read failed at byte " + std::to_string(pos));
    bool zero = true;
    for (unsigned char c : h) zero = zero && c == 0;
    if (zero) break;  // end of archive
    if (!ChecksumOk(h)) throw FileError(path, "not a tar file (bad header checksum at byte " + std::to_string(pos) + ")");
    const int64_t size = Number(h + 124, 12);
    if (size < 0) throw FileError(path, "bad member size field at byte " + std::to_string(pos));
    const int64_t data = pos + kBlock;
    if (size > fd.size() - data) throw FileError(path, "truncated tar (member at byte " + std::to_string(pos) + " runs past the end)");
    const char type = static_cast<char>(h[156]);
    std::string name = Field(h, 100);
    if (std::memcmp(h + 257, "ustar", 5) == 0 && h[345] != 0) name = Field(h + 345, 155) + "/" + name;
    if (type == 'L' || type == 'x') {
      if (size > (1 << 20)) throw FileError(path, "extended header over 1 MiB at byte " + std::to_string(pos));
      std::string text(static_cast<size_t>(size), '\0');
      if (!fd.Read(data, text.data(), size)) throw FileError(path, "read failed at byte " + std::to_string(data));
      long_name = type == 'L' ? Field(reinterpret_cast<const unsigned char*>(text.data()), text.size()) : PaxPath(text);
    } else {
      if (type == '0' || type == '\0' || type == '7') {
        if (!long_name.empty()) name = long_name;
        out.push_back(TarMember{name, data, size});
      }
      long_name.clear();
    }
    pos = data + (size + kBlock - 1) / kBlock * kBlock;
  }
  if (pos < fd.size() && pos + kBlock > fd.size()) throw FileError(path, "truncated tar (a partial header at the end)");
  return out;
}

std::map<std::string, TarMember> IndexTar(const std::string& path) {
  std::map<std::string, TarMember> out;
  for (TarMember& m : ListTar(path)) out[m.name] = std::move(m);
  return out;
}

std::vector<unsigned char> ReadFileRange(const std::string& path, int64_t offset, int64_t size, uint64_t max_bytes,
                                         const std::string& what) {
  if (offset < 0 || size < 0) throw FileError(what, "bad byte range");
  if (static_cast<uint64_t>(size) > max_bytes)
    throw FileError(what, "too large (" + std::to_string(size) + " bytes; at most " + std::to_string(max_bytes) + ")");
  const Fd fd(path, what);
  if (offset > fd.size() || size > fd.size() - offset) throw FileError(what, "truncated (the range runs past the end of " + path + ")");
  std::vector<unsigned char> out(static_cast<size_t>(size));
  if (size > 0 && !fd.Read(offset, out.data(), size)) throw FileError(what, "read failed");
  return out;
}

std::vector<std::pair<std::string, std::vector<unsigned char>>> ReadTar(const std::string& path) {
  std::vector<std::pair<std::string, std::vector<unsigned char>>> out;
  for (const TarMember& m : ListTar(path))
    out.emplace_back(m.name, ReadFileRange(path, m.offset, m.size, uint64_t{1} << 34, path + ":" + m.name));
  return out;
}

}  // namespace fa
