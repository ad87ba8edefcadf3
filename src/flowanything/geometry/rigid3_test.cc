#include "flowanything/geometry/rigid3.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fa {
namespace {

TEST(Rigid3, EulerOrderIsRzRyRx) {
  const double ax = 0.1, ay = -0.2, az = 0.3;
  const cv::Matx33d r = RotationFromEuler(ax, ay, az);
  const cv::Matx33d expect = RotationFromEuler(0, 0, az) * RotationFromEuler(0, ay, 0) * RotationFromEuler(ax, 0, 0);
  EXPECT_LT(cv::norm(r - expect), 1e-15);
  // A small positive ay turns the camera so that a point straight ahead moves to +x (right-handed).
  const cv::Vec3d p = RotationFromEuler(0, 0.1, 0) * cv::Vec3d(0, 0, 1);
  EXPECT_NEAR(p[0], std::sin(0.1), 1e-15);
}

TEST(Rigid3, ComposeAndInverse) {
  const Rigid3 a = Rigid3::FromEuler(1, 2, 3, 0.1, 0.2, 0.3), b = Rigid3::FromEuler(-1, 0.5, 2, -0.3, 0.1, 0.05);
  const cv::Vec3d x(0.3, -0.7, 5);
  EXPECT_LT(cv::norm((a * b).Apply(x) - a.Apply(b.Apply(x))), 1e-12);
  EXPECT_LT(cv::norm(a.Inverse().Apply(a.Apply(x)) - x), 1e-12);
  EXPECT_LT(cv::norm(a.R.t() * a.R - cv::Matx33d::eye()), 1e-12);
}

}  // namespace
}  // namespace fa
