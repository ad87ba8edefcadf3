#include "flowanything/cli/option_parsing.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "flowanything/util/error.h"
#include "flowanything/util/format.h"

namespace fa {

namespace {

// Bounds of motions: translations in scene units, angles in radians.
constexpr double kMaxTranslation = 1e6;
constexpr double kMaxAngle = 2 * 3.14159265358979323846;

}  // namespace

std::vector<double> ParseNumberList(const std::string& text, const std::string& flag) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::logic_error&) {
      throw Error(flag + ": '" + item + "' is not a number");
    }
  }
  return v;
}

std::pair<int, int> ParseSizePair(const std::string& text, const std::string& flag) {
  const std::vector<double> v = ParseNumberList(text, flag);
  if (v.size() != 2 || v[0] != std::floor(v[0]) || v[1] != std::floor(v[1]) || std::abs(v[0]) > 1e6 || std::abs(v[1]) > 1e6)
    throw Error(flag + ": '" + text + "' is not H,W (two whole numbers, e.g. 432,960)");
  return {static_cast<int>(v[0]), static_cast<int>(v[1])};
}

Rigid3 ParseRigidMotion(const std::string& text, const std::string& flag) {
  const std::vector<double> v = ParseNumberList(text, flag);
  for (double x : v)
    if (!std::isfinite(x)) throw Error(flag + ": numbers must be finite, got '" + text + "'");
  auto check_t = [&](double t) {
    if (std::abs(t) > kMaxTranslation)
      throw Error(flag + ": translations must be in -1e6..1e6 scene units, got " + FormatNumber(t));
  };
  if (v.size() == 6) {
    for (int i = 0; i < 3; ++i) check_t(v[i]);
    for (int i = 3; i < 6; ++i)
      if (std::abs(v[i]) > kMaxAngle) throw Error(flag + ": angles must be in -2pi..2pi radians, got " + FormatNumber(v[i]));
    return Rigid3::FromEuler(v[0], v[1], v[2], v[3], v[4], v[5]);
  }
  if (v.size() == 12) {
    for (int i = 9; i < 12; ++i) check_t(v[i]);
    Rigid3 m;
    for (int i = 0; i < 9; ++i) m.R.val[i] = v[i];
    m.t = {v[9], v[10], v[11]};
    const cv::Matx33d e = m.R.t() * m.R - cv::Matx33d::eye();
    if (cv::norm(e) > 1e-4 || cv::determinant(m.R) < 0) throw Error(flag + ": the 9 numbers of R are not a rotation");
    return m;
  }
  throw Error(flag + ": need 6 numbers (tx,ty,tz,ax,ay,az) or 12 (R row-major, then t)");
}

Intrinsics ParseIntrinsicsText(const std::string& text, const std::string& flag) {
  const std::vector<double> v = ParseNumberList(text, flag);
  if (v.size() != 4 || !(v[0] > 0 && v[1] > 0) || !std::isfinite(v[0]) || !std::isfinite(v[1]) ||
      !std::isfinite(v[2]) || !std::isfinite(v[3]))
    throw Error(flag + ": need fx,fy,cx,cy, all finite, with fx, fy > 0; got '" + text + "'");
  return {v[0], v[1], v[2], v[3]};
}

}  // namespace fa
