#include "flowanything/scene/demo_scene.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "flowanything/util/rng.h"

namespace fa {

cv::Mat3b MakeTexture(int width, int height, uint64_t seed) {
  Rng rng(seed);
  cv::Mat3f acc(height, width, cv::Vec3f(0, 0, 0));
  // Value noise at several scales, each a random grid blown up with cubic interpolation.
  for (int scale : {64, 16, 4}) {
    cv::Mat3f grid(height / scale + 2, width / scale + 2);
    for (auto& v : grid) v = cv::Vec3f(rng.Uniform01(), rng.Uniform01(), rng.Uniform01());
    cv::Mat3f up;
    cv::resize(grid, up, cv::Size(grid.cols * scale, grid.rows * scale), 0, 0, cv::INTER_CUBIC);
    acc += up(cv::Rect(0, 0, width, height)) * (scale == 64 ? 120.0 : scale == 16 ? 70.0 : 35.0);
  }
  cv::Mat3b out(height, width);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const float checker = (((x / 24) + (y / 24)) & 1) ? 20.f : -20.f;
      const cv::Vec3f v = acc(y, x);
      out(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(v[0] + checker), cv::saturate_cast<uchar>(v[1] + checker),
                            cv::saturate_cast<uchar>(v[2] + checker));
    }
  return out;
}

DemoScene MakeDemoScene(int width, int height, int variant) {
  DemoScene s;
  s.intrinsics = Intrinsics::FromHorizontalFov(width, height, 60.0);
  const double f = s.intrinsics.fx, cy = s.intrinsics.cy;
  const double camera_height = 1.5, wall = 40.0;
  const cv::Mat3b ground = MakeTexture(width, height, 1 + 10 * variant), sky = MakeTexture(width, height, 2 + 10 * variant);
  s.image.create(height, width);
  s.instances = cv::Mat1i(height, width, 0);
  s.depth.create(height, width);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      // Ground: a ray through row y hits y_cam = camera_height at depth f * h / (y - cy).
      const double z_ground = y > cy ? f * camera_height / (y - cy) : 1e9;
      if (z_ground < wall) {
        s.depth(y, x) = static_cast<float>(z_ground);
        s.image(y, x) = ground(y, x) * 0.8 + cv::Vec3b(20, 40, 30);
      } else {
        s.depth(y, x) = static_cast<float>(wall);
        s.image(y, x) = sky(y, x) * 0.5 + cv::Vec3b(120, 90, 60);
      }
    }
  // Boxes standing on the ground: a fronto-parallel face at depth z, 1.4 m wide and 1.8 m tall.
  struct Box { double x_centre, z, w, h; uint64_t seed; };
  const double shift = variant == 0 ? 0.0 : 0.35 * ((variant * 7) % 9 - 4);  // metres, per variant
  const uint64_t v = 10 * static_cast<uint64_t>(variant);
  const Box boxes[] = {{-1.8 + shift, 4.0, 1.4, 1.8, 3 + v}, {1.5 - shift, 7.0, 1.6, 2.4, 4 + v}, {-0.2 + shift, 12.0, 2.0, 3.0, 5 + v}};
  for (int i = 2; i >= 0; --i) {  // far to near, nearer overwrite
    const Box& b = boxes[i];
    const cv::Mat3b tex = MakeTexture(width, height, b.seed);
    const int x0 = static_cast<int>(std::round(s.intrinsics.cx + f * (b.x_centre - b.w / 2) / b.z));
    const int x1 = static_cast<int>(std::round(s.intrinsics.cx + f * (b.x_centre + b.w / 2) / b.z));
    const int y1 = static_cast<int>(std::round(cy + f * camera_height / b.z));
    const int y0 = static_cast<int>(std::round(cy + f * (camera_height - b.h) / b.z));
    for (int y = std::max(0, y0); y < std::min(height, y1); ++y)
      for (int x = std::max(0, x0); x < std::min(width, x1); ++x) {
        s.depth(y, x) = static_cast<float>(b.z);
        s.image(y, x) = tex(y, x);
        s.instances(y, x) = i + 1;
      }
  }
  return s;
}

}  // namespace fa
