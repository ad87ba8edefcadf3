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
// SpellFields with FlagForField). The marks are ASCII separators; a stray one (in a file name,
// say) becomes '?' when spelled, so no control character reaches a terminal or a file.
inline std::string FieldRef(const std::string& field) {
  std::string ref(1, '\x1e');
  ref.append(field).push_back('\x1f');
  return ref;
}
// `text` with every FieldRef replaced by spell(field); the identity when spell is empty.
inline std::string SpellFields(const std::string& text, const std::function<std::string(const std::string&)>& spell = {}) {
  std::string out;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    const size_t e = c == '\x1e' ? text.find_first_of("\x1e\x1f", i + 1) : std::string::npos;
    if (e != std::string::npos && text[e] == '\x1f') {  // a FieldRef
      const std::string field = text.substr(i + 1, e - i - 1);
      out += spell ? spell(field) : field;
      i = e;
    } else {
      out.push_back(c == '\x1e' || c == '\x1f' ? '?' : c);
    }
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
  OptionError(std::string field, std::string rest)
      : Error(FieldRef(field) + rest), field_(std::move(field)), rest_(std::move(rest)) {}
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
