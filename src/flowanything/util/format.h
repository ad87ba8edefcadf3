#pragma once
// Numbers in messages: the shortest form a stream prints (6 significant digits: 0.4, 1e-08, 2.5).
#include <sstream>
#include <string>

namespace fa {

inline std::string FormatNumber(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace fa
