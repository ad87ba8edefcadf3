#include "flowanything/train/data_spec.h"

#include <cctype>
#include <cstring>

#include "flowanything/datasets/list_samples.h"
#include "flowanything/util/error.h"

namespace fa::train {
namespace {

constexpr int kMaxWeight = 1000000;

// "KIND" of "KIND:PATH" looks like a kind name (so "kind:path" with an unknown kind is an error, not
// a folder called "kind:path"): letters, digits and '-', no '/'.
bool LooksLikeKind(const std::string& s) {
  if (s.empty()) return false;
  for (unsigned char c : s)
    if (!std::isalnum(c) && c != '-') return false;
  return true;
}

DataSpecItem ParseItem(const std::string& text) {
  const std::string where = ": item '" + text + "'";
  if (text.empty()) throw OptionError("data", ": empty item (two '+' in a row, or a '+' at an end)");
  DataSpecItem item;
  std::string rest = text;
  // Weight: a trailing "*N".
  const size_t star = rest.rfind('*');
  if (star != std::string::npos) {
    const std::string w = rest.substr(star + 1);
    if (w.empty() || w.size() > 7 || w.find_first_not_of("0123456789") != std::string::npos)
      throw OptionError("data", where + ": weight '" + w + "' is not a positive integer");
    const long v = std::stol(w);
    if (v < 1 || v > kMaxWeight)
      throw OptionError("data", where + ": weight " + w + " is outside [1, " + std::to_string(kMaxWeight) + "]");
    item.weight = static_cast<int>(v);
    rest = rest.substr(0, star);
  }
  const size_t colon = rest.find(':');
  if (colon != std::string::npos && LooksLikeKind(rest.substr(0, colon))) {
    item.kind = rest.substr(0, colon);
    if (!IsDatasetKind(item.kind))
      throw OptionError("data", where + ": unknown kind '" + item.kind + "' (" + DatasetKindList() + ")");
    item.path = rest.substr(colon + 1);
  } else {
    item.kind = "fa";
    item.path = rest;
  }
  if (item.path.empty()) throw OptionError("data", where + ": empty path");
  return item;
}

}  // namespace



std::vector<DataSpecItem> ParseDataSpec(const std::string& spec) {
  if (spec.empty()) throw OptionError("data", ": is empty (give a data spec, e.g. fa:out/set)");
  std::vector<DataSpecItem> items;
  size_t begin = 0;
  while (true) {
    const size_t plus = spec.find('+', begin);
    items.push_back(ParseItem(spec.substr(begin, plus == std::string::npos ? std::string::npos : plus - begin)));
    if (plus == std::string::npos) break;
    begin = plus + 1;
  }
  return items;
}

std::string FormatDataSpec(const std::vector<DataSpecItem>& items) {
  std::string out;
  for (const DataSpecItem& item : items) {
    if (!out.empty()) out += "+";
    out += item.kind;
    out += ':';
    out += item.path;
    if (item.weight != 1) {
      out += '*';
      out += std::to_string(item.weight);
    }
  }
  return out;
}

}  // namespace fa::train
