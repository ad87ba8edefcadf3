#pragma once
// Whole-file reads and writes with errors that name the file.
#include <string>
#include <vector>

namespace fa {

std::vector<unsigned char> ReadFileBytes(const std::string& path);
void WriteFileBytes(const std::string& path, const void* data, size_t size);
inline void WriteFileBytes(const std::string& path, const std::vector<unsigned char>& bytes) {
  WriteFileBytes(path, bytes.data(), bytes.size());
}

}  // namespace fa
