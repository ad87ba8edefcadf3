#include "flowanything/geometry/rigid3.h"

#include <cmath>

#include <opencv2/core.hpp>

#include "flowanything/util/error.h"
#include "flowanything/util/format.h"

namespace fa {

cv::Matx33d RotationFromEuler(double ax, double ay, double az) {
  const double cx = std::cos(ax), sx = std::sin(ax);
  const double cy = std::cos(ay), sy = std::sin(ay);
  const double cz = std::cos(az), sz = std::sin(az);
  const cv::Matx33d rx(1, 0, 0, 0, cx, -sx, 0, sx, cx);
  const cv::Matx33d ry(cy, 0, sy, 0, 1, 0, -sy, 0, cy);
  const cv::Matx33d rz(cz, -sz, 0, sz, cz, 0, 0, 0, 1);
  return rz * ry * rx;
}

Rigid3 Rigid3::FromEuler(double tx, double ty, double tz, double ax, double ay, double az) {
  return {RotationFromEuler(ax, ay, az), {tx, ty, tz}};
}

Rigid3 ParseRigid3(const std::string& text, const std::string& field) {
  constexpr double kMaxTranslation = 1e6;  // scene units
  constexpr double kMaxAngle = 2 * 3.14159265358979323846;
  const std::vector<double> v = ParseNumbers(text, field);
  for (double x : v)
    if (!std::isfinite(x)) throw OptionError(field, ": numbers must be finite, got '" + text + "'");
  auto check_t = [&](double t) {
    if (std::abs(t) > kMaxTranslation)
      throw OptionError(field, ": translations must be in -1e6..1e6 scene units, got " + FormatNumber(t));
  };
  if (v.size() == 6) {
    for (int i = 0; i < 3; ++i) check_t(v[i]);
    for (int i = 3; i < 6; ++i)
      if (std::abs(v[i]) > kMaxAngle) throw OptionError(field, ": angles must be in -2pi..2pi radians, got " + FormatNumber(v[i]));
    return Rigid3::FromEuler(v[0], v[1], v[2], v[3], v[4], v[5]);
  }
  if (v.size() == 12) {
    for (int i = 9; i < 12; ++i) check_t(v[i]);
    Rigid3 m;
    for (int i = 0; i < 9; ++i) m.R.val[i] = v[i];
    m.t = {v[9], v[10], v[11]};
    const cv::Matx33d e = m.R.t() * m.R - cv::Matx33d::eye();
    if (cv::norm(e) > 1e-4 || cv::determinant(m.R) < 0) throw OptionError(field, ": the 9 numbers of R are not a rotation");
    return m;
  }
  throw OptionError(field, ": need 6 numbers (tx,ty,tz,ax,ay,az) or 12 (R row-major, then t)");
}

}  // namespace fa
