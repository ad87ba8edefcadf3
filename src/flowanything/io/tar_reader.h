#pragma once
// Reading tar files (the webdataset shards TarWriter writes, and other tools' tars): the one tar
// parser. An index of the members (name -> byte range) built from the 512-byte headers alone and
// reads of one member's bytes, so a shard of thousands of samples is never loaded whole.
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace fa {

struct TarMember {
  std::string name;
  int64_t offset = 0;  // of the member's data in the tar
  int64_t size = 0;
};

// The regular-file members of the ustar / GNU / pax tar at `path`, in archive order (ustar prefix,
// GNU 'L' long names and pax 'path' records understood; other entry types skipped). Throws
// fa::Error naming the file for a header that is not a tar header (bad checksum) or a member
// that runs past the end of the file.
std::vector<TarMember> ListTar(const std::string& path);

// The same as name -> member; a later member of the same name replaces an earlier one, as tar
// extraction does.
std::map<std::string, TarMember> IndexTar(const std::string& path);

// Bytes [offset, offset + size) of the regular file `path`; `what` names it in errors. Refuses a
// size over `max_bytes` or a range past the end of the file.
std::vector<unsigned char> ReadFileRange(const std::string& path, int64_t offset, int64_t size, uint64_t max_bytes,
                                         const std::string& what);

// Every regular member as (name, data), in archive order: for small archives, tests and tools.
std::vector<std::pair<std::string, std::vector<unsigned char>>> ReadTar(const std::string& path);

}  // namespace fa
