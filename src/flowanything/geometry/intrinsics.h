#pragma once
// Pinhole intrinsics K = [[fx,0,cx],[0,fy,cy],[0,0,1]], pixel centres at integer coordinates.
#include <string>

#include <opencv2/core/matx.hpp>

namespace fa {

struct Intrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;

  // Square pixels, principal point at the image centre ((W-1)/2, (H-1)/2), focal length from a
  // horizontal field of view in degrees.
  static Intrinsics FromHorizontalFov(int width, int height, double fov_deg);

  cv::Matx33d K() const { return {fx, 0, cx, 0, fy, cy, 0, 0, 1}; }
  cv::Matx33d KInv() const { return {1 / fx, 0, -cx / fx, 0, 1 / fy, -cy / fy, 0, 0, 1}; }
};

// The default horizontal field of view when the user gives none (a typical phone / dashcam lens).
inline constexpr double kDefaultFovDeg = 60.0;

// fx, fy, cx, cy all finite with fx, fy > 0; else OptionError(field, ...) naming the values.
void CheckIntrinsics(const Intrinsics& k, const std::string& field);
// "fx,fy,cx,cy" as option text, checked by CheckIntrinsics; else OptionError(field, ...).
Intrinsics ParseIntrinsics(const std::string& text, const std::string& field);

}  // namespace fa
