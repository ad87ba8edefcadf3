#include "flowanything/geometry/rigid3.h"

#include <cmath>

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

}  // namespace fa
