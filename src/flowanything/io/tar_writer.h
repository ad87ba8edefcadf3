#pragma once
// A minimal POSIX ustar writer for dataset shards: regular files only, fixed owner and time so that
// the same members give the same bytes. Readable with plain `tar` and the `webdataset` library.
#include <cstdio>
#include <string>
#include <vector>

namespace fa {

class TarWriter {
 public:
  // Creates (truncates) `path`; throws fa::Error naming it on failure.
  explicit TarWriter(const std::string& path);
  ~TarWriter();
  TarWriter(const TarWriter&) = delete;
  TarWriter& operator=(const TarWriter&) = delete;

  // name: at most 100 bytes, no directories needed.
  void Add(const std::string& name, const std::vector<unsigned char>& data);
  // Writes the end-of-archive blocks, flushes and closes; the file is complete after this.
  void Finish();

 private:
  void Write(const void* p, size_t n);
  std::string path_;
  FILE* f_ = nullptr;
};

// Reading tars: io/tar_reader.h.

}  // namespace fa
