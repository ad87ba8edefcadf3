#include "flowanything/cli/option_parsing.h"

#include <cmath>

#include "flowanything/util/error.h"
#include "flowanything/util/format.h"

namespace fa {

namespace {

// f() with an OptionError of its option text turned into an Error naming `flag`.
template <typename F>
auto NamingFlag(const std::string& flag, F f) {
  try {
    return f();
  } catch (const OptionError& e) {
    throw Error(flag + e.rest());
  }
}

}  // namespace

std::string FieldForFlag(const std::string& flag) {
  const size_t begin = flag.find_first_not_of('-');
  std::string field = begin == std::string::npos ? "" : flag.substr(begin);
  for (char& c : field)
    if (c == '-') c = '_';
  return field;
}

std::vector<double> ParseNumberList(const std::string& text, const std::string& flag) {
  return NamingFlag(flag, [&] { return ParseNumbers(text, flag); });
}

std::pair<int, int> ParseSizePair(const std::string& text, const std::string& flag) {
  const std::vector<double> v = ParseNumberList(text, flag);
  if (v.size() != 2 || v[0] != std::floor(v[0]) || v[1] != std::floor(v[1]) || std::abs(v[0]) > 1e6 || std::abs(v[1]) > 1e6)
    throw Error(flag + ": '" + text + "' is not H,W (two whole numbers, e.g. 432,960)");
  return {static_cast<int>(v[0]), static_cast<int>(v[1])};
}

Rigid3 ParseRigidMotion(const std::string& text, const std::string& flag) {
  return NamingFlag(flag, [&] { return ParseRigid3(text, flag); });
}

Intrinsics ParseIntrinsicsText(const std::string& text, const std::string& flag) {
  return NamingFlag(flag, [&] { return ParseIntrinsics(text, flag); });
}

GeneratorOptions GeneratorFlags::Resolve() const {
  GeneratorOptions o = options;
  o.ranges = MotionRanges::Preset(preset);
  for (const std::string& r : ranges) o.ranges.Override(r, "range");
  if (!motion.empty()) o.motion = ParseRigid3(motion, "motion");
  for (const std::string& m : object_motions) o.objects.AddExplicitOwn(m, "object_motion");
  o.inpainter = MakeInpainter(inpaint);  // an unknown name or bad parameter fails here
  o.Check();
  return o;
}

}  // namespace fa
