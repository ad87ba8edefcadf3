#pragma once
// One error type for everything a user can cause (bad files, bad flags). Its message is one line
// that names the file or option and the problem; the CLI prints it and exits non-zero.
#include <stdexcept>
#include <string>

namespace fa {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// "PATH: problem" — the shape of every file error.
inline Error FileError(const std::string& path, const std::string& problem) {
  return Error(path + ": " + problem);
}

}  // namespace fa
