#pragma once
// Test-only helpers of the fa_train tests (header only, so nothing of it enters the library):
// textured images, smooth flows, synthetic pairs that a flow explains exactly, tiny dataset files.
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "flowanything/io/file.h"
#include "flowanything/util/rng.h"

namespace fa::train::testing {

// A smooth random RGB texture: noise at 1/4 resolution, upscaled bicubically and blurred, so that
// bilinear resampling of it is accurate to a few grey levels.
inline cv::Mat3b Texture(int w, int h, uint64_t seed) {
  Rng rng(seed);
  cv::Mat3f small(std::max(2, h / 4), std::max(2, w / 4));
  for (auto& p : small)
    p = cv::Vec3f(static_cast<float>(rng.Uniform(0, 255)), static_cast<float>(rng.Uniform(0, 255)),
                  static_cast<float>(rng.Uniform(0, 255)));
  cv::Mat3f big;
  cv::resize(small, big, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);
  cv::GaussianBlur(big, big, cv::Size(0, 0), 1.2);
  cv::Mat3b out;
  big.convertTo(out, CV_8U);
  return out;
}

// u = 4 + 3 sin(2 pi y / h), v = -2 + 2 cos(2 pi x / w): smooth, not a plain translation.
inline cv::Mat2f SmoothFlow(int w, int h) {
  cv::Mat2f f(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      f(y, x) = cv::Vec2f(static_cast<float>(4 + 3 * std::sin(2 * M_PI * y / h)), static_cast<float>(-2 + 2 * std::cos(2 * M_PI * x / w)));
  return f;
}

// img1(x) = img2(x + flow(x)) by construction (img2 a texture, img1 sampled from it).
inline void SyntheticPair(int w, int h, uint64_t seed, cv::Mat3b* img1, cv::Mat3b* img2, cv::Mat2f* flow) {
  *img2 = Texture(w, h, seed);
  *flow = SmoothFlow(w, h);
  cv::Mat2f map(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) map(y, x) = cv::Vec2f(x + (*flow)(y, x)[0], y + (*flow)(y, x)[1]);
  cv::remap(*img2, *img1, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
}

// Binary PPM (P6) bytes of an RGB image.
inline std::vector<unsigned char> PpmBytes(const cv::Mat3b& rgb) {
  const std::string header = "P6\n" + std::to_string(rgb.cols) + " " + std::to_string(rgb.rows) + "\n255\n";
  std::vector<unsigned char> b(header.begin(), header.end());
  for (int y = 0; y < rgb.rows; ++y) b.insert(b.end(), rgb.ptr<uchar>(y), rgb.ptr<uchar>(y) + rgb.cols * 3);
  return b;
}

inline void MakeDirs(const std::string& p) { std::filesystem::create_directories(p); }

// The first `keep` bytes of a file, written back: a truncated file.
inline void Truncate(const std::string& path, size_t keep) {
  std::vector<unsigned char> b = ReadFileBytes(path);
  b.resize(std::min(keep, b.size()));
  WriteFileBytes(path, b);
}

}  // namespace fa::train::testing
