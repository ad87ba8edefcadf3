#include "flowanything/io/tar_writer.h"

#include <cerrno>
#include <cstring>

#include "flowanything/io/file.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

constexpr size_t kBlock = 512;

void Octal(char* field, size_t width, unsigned long long value) {
  // width - 1 octal digits and a NUL.
  std::snprintf(field, width, "%0*llo", static_cast<int>(width - 1), value);
}

}  // namespace

TarWriter::TarWriter(const std::string& path) : path_(path) {
  f_ = std::fopen(path.c_str(), "wb");
  if (!f_) throw FileError(path, std::string("cannot write: ") + std::strerror(errno));
}

TarWriter::~TarWriter() {
  if (f_) std::fclose(f_);
}

void TarWriter::Write(const void* p, size_t n) {
  if (n == 0) return;  // an empty member's data() may be null, which fwrite must not get (UBSan)
  if (std::fwrite(p, 1, n, f_) != n) throw FileError(path_, "write failed (disk full?)");
}

void TarWriter::Add(const std::string& name, const std::vector<unsigned char>& data) {
  if (name.empty() || name.size() > 100) throw FileError(path_, "tar member name too long: " + name);
  char h[kBlock];
  std::memset(h, 0, sizeof h);
  std::memcpy(h, name.data(), name.size());
  Octal(h + 100, 8, 0644);
  Octal(h + 108, 8, 0);
  Octal(h + 116, 8, 0);
  Octal(h + 124, 12, data.size());
  Octal(h + 136, 12, 0);  // mtime 0: the same members give the same bytes
  h[156] = '0';
  std::memcpy(h + 257, "ustar", 6);
  std::memcpy(h + 263, "00", 2);
  std::memset(h + 148, ' ', 8);
  unsigned sum = 0;
  for (unsigned char c : h) sum += c;
  std::snprintf(h + 148, 8, "%06o", sum);
  h[155] = ' ';
  Write(h, kBlock);
  Write(data.data(), data.size());
  static const char zeros[kBlock] = {};
  if (data.size() % kBlock) Write(zeros, kBlock - data.size() % kBlock);
}

void TarWriter::Finish() {
  static const char zeros[2 * kBlock] = {};
  Write(zeros, sizeof zeros);
  const bool flushed = std::fflush(f_) == 0;
  const bool closed = std::fclose(f_) == 0;  // a late write error (quota, NFS) shows here
  f_ = nullptr;
  if (!flushed || !closed) throw FileError(path_, "write failed (disk full?)");
}

void ReplaceTarMembers(const std::string& path, const std::map<std::string, std::vector<unsigned char>>& replaced) {
  const std::vector<TarMember> members = ListTar(path);
  for (const auto& [name, data] : replaced) {
    bool found = false;
    for (const TarMember& m : members) found = found || m.name == name;
    if (!found) throw FileError(path, "has no member " + name);
  }
  AtomicFile out(path);
  {
    TarWriter w(out.temp_path());
    for (const TarMember& m : members) {
      const auto r = replaced.find(m.name);
      w.Add(m.name, r != replaced.end() ? r->second : ReadFileRange(path, m.offset, m.size, uint64_t{1} << 34, path + ":" + m.name));
    }
    w.Finish();
  }
  out.Commit();
}

}  // namespace fa
