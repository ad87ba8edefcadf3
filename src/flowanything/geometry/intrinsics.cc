#include "flowanything/geometry/intrinsics.h"

#include <cmath>
#include <numbers>

#include "flowanything/util/error.h"
#include "flowanything/util/format.h"

namespace fa {

Intrinsics Intrinsics::FromHorizontalFov(int width, int height, double fov_deg) {
  const double f = 0.5 * width / std::tan(0.5 * fov_deg * std::numbers::pi / 180.0);
  return {f, f, 0.5 * (width - 1), 0.5 * (height - 1)};
}

namespace {

const char* kIntrinsicsRule = ": need fx,fy,cx,cy, all finite, with fx, fy > 0; got '";

}  // namespace

void CheckIntrinsics(const Intrinsics& k, const std::string& field) {
  if (!(k.fx > 0 && k.fy > 0) || !std::isfinite(k.fx) || !std::isfinite(k.fy) || !std::isfinite(k.cx) || !std::isfinite(k.cy))
    throw OptionError(field, kIntrinsicsRule + FormatNumber(k.fx) + "," + FormatNumber(k.fy) + "," + FormatNumber(k.cx) +
                                 "," + FormatNumber(k.cy) + "'");
}

Intrinsics ParseIntrinsics(const std::string& text, const std::string& field) {
  const std::vector<double> v = ParseNumbers(text, field);
  if (v.size() != 4) throw OptionError(field, kIntrinsicsRule + text + "'");
  const Intrinsics k{v[0], v[1], v[2], v[3]};
  try {
    CheckIntrinsics(k, field);
  } catch (const OptionError&) {
    throw OptionError(field, kIntrinsicsRule + text + "'");  // the text as given
  }
  return k;
}

}  // namespace fa
