#pragma once
// Rigid motion X_t = R X_s + t mapping source-camera coordinates to target-camera coordinates.
#include <string>

#include <opencv2/core/matx.hpp>

namespace fa {

struct Rigid3 {
  cv::Matx33d R = cv::Matx33d::eye();
  cv::Vec3d t = {0, 0, 0};

  static Rigid3 Identity() { return {}; }
  // Euler convention (documented in docs/conventions.md): R = Rz(az) * Ry(ay) * Rx(ax), angles in
  // radians; i.e. rotate about the camera's x axis first, then y, then z (fixed axes).
  static Rigid3 FromEuler(double tx, double ty, double tz, double ax, double ay, double az);

  cv::Vec3d Apply(const cv::Vec3d& x) const { return R * x + t; }
  // (this * other)(x) = this(other(x)).
  Rigid3 operator*(const Rigid3& other) const { return {R * other.R, R * other.t + t}; }
  Rigid3 Inverse() const { return {R.t(), -(R.t() * t)}; }
};

cv::Matx33d RotationFromEuler(double ax, double ay, double az);

// A motion as option text: tx,ty,tz,ax,ay,az (radians, FromEuler) or 12 numbers (R row-major,
// then t); finite, |t| <= 1e6, |angle| <= 2 pi, R a rotation. Else OptionError(field, ...).
Rigid3 ParseRigid3(const std::string& text, const std::string& field);

}  // namespace fa
