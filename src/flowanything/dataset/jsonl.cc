#include "flowanything/dataset/jsonl.h"

#include <unistd.h>

#include <filesystem>

#include "flowanything/io/file.h"
#include "flowanything/util/error.h"

namespace fa {

std::vector<JsonLine> ReadJsonLines(const std::string& path, JsonLinesMode mode) {
  const std::vector<unsigned char> bytes = ReadFileBytes(path, uint64_t{8} << 30);  // manifests of big runs
  std::vector<JsonLine> lines;
  size_t start = 0;
  int number = 0;
  while (start < bytes.size()) {
    size_t end = start;
    while (end < bytes.size() && bytes[end] != '\n') ++end;
    const bool terminated = end < bytes.size();
    ++number;
    const std::string text(bytes.begin() + start, bytes.begin() + end);
    start = end + 1;
    if (!terminated && mode == JsonLinesMode::kLenient) break;  // cut short by a crash
    if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      lines.push_back({number, nlohmann::json::parse(text)});
    } catch (const nlohmann::json::exception&) {
      throw FileError(path, "line " + std::to_string(number) + " is not valid JSON");
    }
  }
  return lines;
}

namespace {

// Length of the valid UTF-8 sequence at p[0..n), 0 if none (RFC 3629: no overlongs, surrogates
// or code points over U+10FFFF).
size_t Utf8SequenceLength(const unsigned char* p, size_t n) {
  const unsigned char c = p[0];
  if (c < 0x80) return 1;
  size_t len;
  unsigned char lo = 0x80, hi = 0xBF;
  if (c >= 0xC2 && c <= 0xDF) len = 2;
  else if (c == 0xE0) len = 3, lo = 0xA0;
  else if (c == 0xED) len = 3, hi = 0x9F;
  else if (c >= 0xE1 && c <= 0xEF) len = 3;
  else if (c == 0xF0) len = 4, lo = 0x90;
  else if (c >= 0xF1 && c <= 0xF3) len = 4;
  else if (c == 0xF4) len = 4, hi = 0x8F;
  else return 0;
  if (n < len) return 0;
  if (p[1] < lo || p[1] > hi) return 0;
  for (size_t i = 2; i < len; ++i)
    if (p[i] < 0x80 || p[i] > 0xBF) return 0;
  return len;
}

void EscapeStrings(nlohmann::json& j) {
  if (j.is_string()) {
    j = EscapeNonUtf8(j.get_ref<const std::string&>());
  } else if (j.is_array()) {
    for (nlohmann::json& v : j) EscapeStrings(v);
  } else if (j.is_object()) {
    nlohmann::json out = nlohmann::json::object();
    for (auto it = j.begin(); it != j.end(); ++it) {
      nlohmann::json v = it.value();
      EscapeStrings(v);
      out[EscapeNonUtf8(it.key())] = std::move(v);
    }
    j = std::move(out);
  }
}

}  // namespace

bool IsValidUtf8(const std::string& bytes) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  for (size_t i = 0, n = bytes.size(); i < n;) {
    const size_t len = Utf8SequenceLength(p + i, n - i);
    if (len == 0) return false;
    i += len;
  }
  return true;
}

std::string EscapeNonUtf8(const std::string& bytes) {
  if (IsValidUtf8(bytes)) return bytes;
  static const char* hex = "0123456789ABCDEF";
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  std::string out;
  for (size_t i = 0, n = bytes.size(); i < n;) {
    const size_t len = Utf8SequenceLength(p + i, n - i);
    if (len == 0 || p[i] == '%') {
      out += '%';
      out += hex[p[i] >> 4];
      out += hex[p[i] & 15];
      ++i;
    } else {
      out.append(bytes, i, len);
      i += len;
    }
  }
  return out;
}

std::string UnescapeNonUtf8(const std::string& text) {
  auto val = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  std::string out;
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '%' && i + 2 < text.size() && val(text[i + 1]) >= 0 && val(text[i + 2]) >= 0) {
      out += static_cast<char>(val(text[i + 1]) * 16 + val(text[i + 2]));
      i += 2;
    } else {
      out += text[i];
    }
  }
  return out;
}

std::string JsonLineText(const nlohmann::json& j) {
  try {
    return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::strict) + "\n";
  } catch (const nlohmann::json::type_error&) {  // a string that is not UTF-8
    nlohmann::json escaped = j;
    EscapeStrings(escaped);
    return escaped.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  }
}

JsonLinesFile::JsonLinesFile(std::string path, const std::vector<nlohmann::json>& keep, bool lazy) : path_(std::move(path)) {
  if (lazy && keep.empty()) {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
    return;
  }
  std::string text;
  for (const nlohmann::json& j : keep) text += JsonLineText(j);
  WriteFileAtomically(path_, text);
  lines_ = static_cast<long>(keep.size());
}

JsonLinesFile::~JsonLinesFile() = default;

long JsonLinesFile::lines() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return lines_;
}

void JsonLinesFile::Append(const nlohmann::json& line) {
  const std::string text = JsonLineText(line);
  std::lock_guard<std::mutex> lock(mutex_);
  FILE* f = std::fopen(path_.c_str(), "ab");
  if (!f) throw FileError(path_, "cannot append a line");
  const long before = std::ftell(f);
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fflush(f) == 0;
  if (!ok && before >= 0 && ::ftruncate(fileno(f), before) != 0) {
    // nothing more to do: the error below names the file
  }
  std::fclose(f);
  if (!ok) throw FileError(path_, "cannot append a line (disk full?)");
  ++lines_;
}

}  // namespace fa
