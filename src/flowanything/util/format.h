#pragma once
// Numbers in messages: the shortest form a stream prints (6 significant digits: 0.4, 1e-08, 2.5);
// and numbers in option text: comma-separated lists ("1,2.5,-3").
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "flowanything/util/error.h"

namespace fa {

inline std::string FormatNumber(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// "1,2.5,-3" -> {1, 2.5, -3}: every comma-separated item a whole number text (callers check
// finiteness and ranges); else OptionError(field, ": 'ITEM' is not a number").
inline std::vector<double> ParseNumbers(const std::string& text, const std::string& field) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::logic_error&) {
      throw OptionError(field, ": '" + item + "' is not a number");
    }
  }
  return v;
}

}  // namespace fa
