#pragma once
// Reading webdataset shards in place: an index of a tar's members (name -> byte range) built from
// the 512-byte headers alone, and reads of one member's bytes, so a shard of thousands of samples is
// never loaded whole (io/tar_writer.h ReadTar is for small archives).
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace fa::train {

struct TarMember {
  int64_t offset = 0;  // of the member's data in the tar
  int64_t size = 0;
};

// The regular-file members of the ustar / GNU / pax tar at `path` (ustar prefix, GNU 'L' long names
// and pax 'path' records understood; other entry types skipped). A later member of the same name
// replaces an earlier one, as tar extraction does. Throws fa::Error naming the file for a header
// that is not a tar header or a member that runs past the end of the file.
std::map<std::string, TarMember> IndexTar(const std::string& path);

// Bytes [offset, offset + size) of the regular file `path`; `what` names it in errors. Refuses a
// size over `max_bytes` or a range past the end of the file.
std::vector<unsigned char> ReadFileRange(const std::string& path, int64_t offset, int64_t size, uint64_t max_bytes,
                                         const std::string& what);

}  // namespace fa::train
