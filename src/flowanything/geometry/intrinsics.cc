#include "flowanything/geometry/intrinsics.h"

#include <cmath>
#include <numbers>

namespace fa {

Intrinsics Intrinsics::FromHorizontalFov(int width, int height, double fov_deg) {
  const double f = 0.5 * width / std::tan(0.5 * fov_deg * std::numbers::pi / 180.0);
  return {f, f, 0.5 * (width - 1), 0.5 * (height - 1)};
}

}  // namespace fa
