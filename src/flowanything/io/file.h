#pragma once
// Whole-file reads and writes with errors that name the file, and the one way a file or folder is
// put in place whole or not at all.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "flowanything/util/error.h"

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

// ---- Atomic writes ----
// The one temporary-name convention: what will become FINAL is written as FINAL + ".partial" in
// the same folder (so that the rename is atomic: same file system) and renamed into place when
// complete. A kill leaves only names ending in ".partial", which the resume and debris scans
// (controllers/run_plan.cc, DatasetLayout::SampleIdOfName, the training run folder) recognise
// with IsPartialName and remove. No fsync: the guarantee is "never half a file under the final
// name", not durability across a power cut.
inline constexpr std::string_view kPartialSuffix = ".partial";
inline std::string PartialPath(const std::string& final_path) { return final_path + std::string(kPartialSuffix); }
// True for a file or folder name (or path) of that convention: something, then ".partial".
inline bool IsPartialName(std::string_view name) {
  return name.size() > kPartialSuffix.size() && name.ends_with(kPartialSuffix);
}
// Renames PartialPath(final_path) onto final_path (replacing a file there; a folder there must be
// removed first). Throws FileError(final_path, "cannot write (REASON)").
void CommitPartial(const std::string& final_path);

// A guard for one file or folder written under PartialPath(path): write to temp_path() (or with
// Write), then Commit(). If it is destroyed uncommitted (an exception on the way), the temporary
// is removed, so an error leaves nothing behind; only a kill leaves ".partial" debris.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path) : path_(std::move(path)), temp_(PartialPath(path_)) {}
  AtomicFile(AtomicFile&& other) noexcept
      : path_(std::move(other.path_)), temp_(std::move(other.temp_)), pending_(other.pending_) {
    other.pending_ = false;
  }
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  AtomicFile& operator=(AtomicFile&&) = delete;
  ~AtomicFile();

  const std::string& path() const { return path_; }
  const std::string& temp_path() const { return temp_; }
  // Writes the whole temporary file; errors name path(), the file the caller asked for.
  void Write(const void* data, size_t size);
  void Write(const std::vector<unsigned char>& bytes) { Write(bytes.data(), bytes.size()); }
  void Write(std::string_view text) { Write(text.data(), text.size()); }
  // Runs write(temp_path()), for writers that take a path; fa::Errors naming the temporary are
  // rethrown naming path(). A writer that picks the format by extension must be told it: the
  // temporary's extension is ".partial".
  template <typename F>
  void WriteWith(F&& write) {
    try {
      write(temp_);
    } catch (const Error& e) {
      RethrowNamingPath(e);
    }
  }
  // Renames the temporary into place (CommitPartial); afterwards the destructor leaves it alone.
  void Commit();

 private:
  [[noreturn]] void RethrowNamingPath(const Error& e) const;
  std::string path_, temp_;
  bool pending_ = true;  // the temporary may exist and is ours to remove
};

// `bytes` as the whole of `path`, or (on an error, which names `path`) no change to it at all.
void WriteFileAtomically(const std::string& path, const void* data, size_t size);
inline void WriteFileAtomically(const std::string& path, const std::vector<unsigned char>& bytes) {
  WriteFileAtomically(path, bytes.data(), bytes.size());
}
inline void WriteFileAtomically(const std::string& path, std::string_view text) {
  WriteFileAtomically(path, text.data(), text.size());
}

}  // namespace fa
