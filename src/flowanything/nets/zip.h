// Minimal ZIP reading and writing for torch checkpoints (no torch dependency).
//
// Reading: the central directory is authoritative (ZIP64 end-of-central-directory, ZIP64 extra
// fields, stored and deflate entries, CRC-32 verified). Every offset and length is bounds-checked;
// anything malformed throws CheckpointError naming the file. Writing: stored entries in the exact
// layout torch 1.13 `torch.save` produces (PyTorchStreamWriter/miniz: 64-byte aligned data through
// an "FB" padding extra field, data descriptors, ZIP64 end records).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace fa::nets {

// Every checkpoint read/write/load problem: the message names the file.
class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads a whole file into memory; throws CheckpointError if it cannot be opened or read.
std::vector<uint8_t> ReadFileBytes(const std::string& path);

class ZipReader {
 public:
  struct Entry {
    std::string name;
    uint64_t local_header_offset = 0;
    uint64_t compressed_size = 0;
    uint64_t uncompressed_size = 0;
    uint32_t crc32 = 0;
    uint16_t method = 0;  // 0 = stored, 8 = deflate
  };

  // `bytes` must outlive the reader. `path` is only used in error messages.
  ZipReader(const std::vector<uint8_t>& bytes, std::string path);

  const std::vector<Entry>& entries() const { return entries_; }
  const Entry* Find(std::string_view name) const;
  // The uncompressed contents (CRC-checked).
  std::vector<uint8_t> Read(const Entry& entry) const;
  // For stored entries: a view into the file bytes (CRC-checked); data/size valid while `bytes` is.
  std::string_view View(const Entry& entry) const;

  // True if the buffer starts like a zip local file header.
  static bool LooksLikeZip(const std::vector<uint8_t>& bytes);

 private:
  [[noreturn]] void Fail(const std::string& what) const;
  uint64_t DataOffset(const Entry& entry) const;

  const std::vector<uint8_t>& bytes_;
  std::string path_;
  std::vector<Entry> entries_;
};

// Writes stored (uncompressed) entries the way torch 1.13's PyTorchStreamWriter does.
class ZipWriter {
 public:
  explicit ZipWriter(std::string path);  // path: for error messages and Finish()
  void Add(const std::string& name, std::string_view data);
  // Writes central directory + ZIP64 end records and saves the file; throws CheckpointError.
  void Finish();
  const std::vector<uint8_t>& bytes() const { return out_; }

 private:
  struct Record {
    std::string name;
    uint64_t offset;
    uint64_t size;
    uint32_t crc;
  };
  std::string path_;
  std::vector<uint8_t> out_;
  std::vector<Record> records_;
};

}  // namespace fa::nets
