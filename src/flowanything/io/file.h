#pragma once
// Whole-file reads and writes with errors that name the file.
#include <cstdint>
#include <string>
#include <vector>

namespace fa {

// Largest file ReadFileBytes reads unless told otherwise (1 GiB).
inline constexpr uint64_t kDefaultMaxFileBytes = uint64_t{1} << 30;

// Reads a whole regular file (links followed). Anything else (a FIFO, a device such as /dev/zero,
// a socket, a folder) is refused at once without reading, never waited on; so is a file larger
// than `max_bytes`. Errors are fa::Error naming the file (and the limit).
std::vector<unsigned char> ReadFileBytes(const std::string& path, uint64_t max_bytes = kDefaultMaxFileBytes);
void WriteFileBytes(const std::string& path, const void* data, size_t size);
inline void WriteFileBytes(const std::string& path, const std::vector<unsigned char>& bytes) {
  WriteFileBytes(path, bytes.data(), bytes.size());
}

}  // namespace fa
