#pragma once
// One error type for everything a user can cause (bad files, bad flags). Its message is one line
// that names the file or option and the problem; the CLI prints it and exits non-zero.
#include <cctype>
#include <stdexcept>
#include <string>

namespace fa {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// A bad value of an option field: the *where* (the field, e.g. "depth_kind") is kept apart from the
// message, so the library names its own fields and only the CLI turns them into flags
// ("--depth-kind"). what() is field + rest, e.g. "planes: need at least 2 planes".
class OptionError : public Error {
 public:
  OptionError(std::string field, std::string rest) : Error(field + rest), field_(std::move(field)), rest_(std::move(rest)) {}
  const std::string& field() const { return field_; }
  const std::string& rest() const { return rest_; }  // starts with ": " or " "

 private:
  std::string field_, rest_;
};

// "PATH: problem" — the shape of every file error.
inline Error FileError(const std::string& path, const std::string& problem) {
  return Error(path + ": " + problem);
}

// The first line of `text`, trimmed, at most `max_chars` long: libraries' messages are multi-line.
inline std::string FirstLine(const std::string& text, size_t max_chars = 300) {
  size_t b = 0;
  while (b < text.size() && std::isspace(static_cast<unsigned char>(text[b]))) ++b;
  size_t e = text.find_first_of("\r\n", b);
  if (e == std::string::npos) e = text.size();
  while (e > b && std::isspace(static_cast<unsigned char>(text[e - 1]))) --e;
  std::string line = text.substr(b, e - b);
  if (line.size() > max_chars) line = line.substr(0, max_chars) + "...";
  return line;
}

}  // namespace fa
