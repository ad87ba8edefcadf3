#pragma once
// One error type for everything a user can cause (bad files, bad flags). Its message is one line
// that names the file or option and the problem; the CLI prints it and exits non-zero.
#include <cctype>
#include <functional>
#include <stdexcept>
#include <string>

namespace fa {

// A message that advises setting an option names the option's field through FieldRef("resume"), never
// its flag: the library's what() spells it as the field ("resume"), the CLI as its flag ("--resume",
// SpellFields with FlagForField). The marks are ASCII separators, which no path or value contains.
inline std::string FieldRef(const std::string& field) {
  std::string ref(1, '\x1e');
  ref.append(field).push_back('\x1f');
  return ref;
}
// `text` with every FieldRef replaced by spell(field); the identity when spell is empty.
inline std::string SpellFields(const std::string& text, const std::function<std::string(const std::string&)>& spell = {}) {
  std::string out;
  size_t i = 0;
  while (i < text.size()) {
    const size_t b = text.find('\x1e', i);
    const size_t e = b == std::string::npos ? b : text.find('\x1f', b + 1);
    if (e == std::string::npos) {
      out.append(text, i, std::string::npos);
      break;
    }
    const std::string field = text.substr(b + 1, e - b - 1);
    out.append(text, i, b - i).append(spell ? spell(field) : field);
    i = e + 1;
  }
  return out;
}

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(SpellFields(message)), message_(message) {}
  // The message with its FieldRefs spelled by `spell` (the CLI: as flags).
  std::string Spelled(const std::function<std::string(const std::string&)>& spell) const { return SpellFields(message_, spell); }

 private:
  std::string message_;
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
