#pragma once
// A minimal POSIX ustar writer for dataset shards: regular files only, fixed owner and time so that
// the same members give the same bytes. Readable with plain `tar` and the `webdataset` library.
#include <cstdio>
#include <map>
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

// Rewrites the tar at `path` whole (as PATH.partial, then renamed: io/file.h) with the data of the
// members named in `replaced` swapped for the given bytes; every other member, and the order of
// all, stay as they were. Members must be regular files named in at most 100 bytes (TarWriter's
// tars are); entries of other types (directories, links, pax globals) are not kept, and the new
// tar is a regular file with the default mode (a symlinked shard is replaced by the file). Throws
// fa::Error naming the file; on an error the original is left untouched.
void ReplaceTarMembers(const std::string& path, const std::map<std::string, std::vector<unsigned char>>& replaced);

// Reading tars: io/tar_reader.h.

}  // namespace fa
