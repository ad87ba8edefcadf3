// The weight-free default depth: a ground plane by image row, refined along image edges.
#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "flowanything/models/network_models.h"
#include "flowanything/util/check.h"

namespace fa {
namespace {

// One recursive pass along a line: forward then backward, feedback weight a^d (d: domain distance).
void RecursivePass(float* j, const float* d, int n, int stride, float a) {
  for (int i = 1; i < n; ++i) {
    const float v = std::pow(a, d[i * stride]);
    j[i * stride] += v * (j[(i - 1) * stride] - j[i * stride]);
  }
  for (int i = n - 2; i >= 0; --i) {
    const float v = std::pow(a, d[(i + 1) * stride]);
    j[i * stride] += v * (j[(i + 1) * stride] - j[i * stride]);
  }
}

}  // namespace

cv::Mat1f DomainTransformFilter(const cv::Mat1f& map, const cv::Mat3b& guide, double sigma_s, double sigma_r) {
  FA_CHECK(map.size() == guide.size());
  const int w = map.cols, h = map.rows;
  // Domain distances between neighbours: 1 + sigma_s / sigma_r * sum_c |dI_c| (I in 0..1).
  const float k = static_cast<float>(sigma_s / sigma_r / 255.0);
  cv::Mat1f dx(h, w, 1.f), dy(h, w, 1.f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const cv::Vec3b& p = guide(y, x);
      if (x > 0) {
        const cv::Vec3b& q = guide(y, x - 1);
        dx(y, x) = 1.f + k * (std::abs(p[0] - q[0]) + std::abs(p[1] - q[1]) + std::abs(p[2] - q[2]));
      }
      if (y > 0) {
        const cv::Vec3b& q = guide(y - 1, x);
        dy(y, x) = 1.f + k * (std::abs(p[0] - q[0]) + std::abs(p[1] - q[1]) + std::abs(p[2] - q[2]));
      }
    }
  cv::Mat1f j = map.clone();
  constexpr int kIterations = 3;
  for (int i = 0; i < kIterations; ++i) {
    const double sigma_h =
        sigma_s * std::sqrt(3.0) * std::pow(2.0, kIterations - i - 1) / std::sqrt(std::pow(4.0, kIterations) - 1);
    const float a = static_cast<float>(std::exp(-std::sqrt(2.0) / sigma_h));
    for (int y = 0; y < h; ++y) RecursivePass(j[y], dx[y], w, 1, a);
    for (int x = 0; x < w; ++x) RecursivePass(j[0] + x, dy[0] + x, h, w, a);
  }
  return j;
}

cv::Mat1f GeometricDepthPrior::InverseDepth(const cv::Mat3b& image) {
  const int w = image.cols, h = image.rows;
  // 1. Ground plane seen by a level camera: disparity proportional to the distance below the
  //    horizon (40% down the image), and far background (a tenth of the nearest disparity) above.
  const double horizon = 0.4 * (h - 1), p_far = 0.1;
  std::vector<float> ground(h);
  for (int y = 0; y < h; ++y) {
    const double below = h > 1 ? std::max(0.0, (y - horizon) / (h - 1 - horizon)) : 0.0;
    ground[y] = static_cast<float>(p_far + (1 - p_far) * below);
  }
  // 2. Regions: connected areas between the photo's edges (Canny on a slightly blurred photo,
  //    per colour channel, edges dilated by one pixel so that regions close).
  cv::Mat3b guide;
  cv::GaussianBlur(image, guide, cv::Size(0, 0), 1.5);
  cv::Mat1b edges(h, w, uchar(0));
  std::vector<cv::Mat> channels;
  cv::split(guide, channels);
  for (const cv::Mat& c : channels) {  // per channel: colour edges count even at equal brightness
    cv::Mat1b e;
    cv::Canny(c, e, 30, 90);
    edges |= e;
  }
  cv::dilate(edges, edges, cv::Mat());
  cv::Mat1i labels;
  cv::Mat stats, centroids;
  const int n = cv::connectedComponentsWithStats(edges == 0, labels, stats, centroids, 4, CV_32S);
  // 3. Things stand on the ground ("pop-up"): an upright region (at least 0.6 times as tall as wide,
  //    at least 0.1% of the image, not reaching the bottom row, where its contact with the ground
  //    is out of view) takes the disparity of the ground at its lowest row. Everything else, wide
  //    regions such as the ground itself and the edges, follows the ground plane.
  std::vector<float> region(n, -1.f);
  for (int i = 1; i < n; ++i) {
    const int bw = stats.at<int>(i, cv::CC_STAT_WIDTH), bh = stats.at<int>(i, cv::CC_STAT_HEIGHT);
    const int top = stats.at<int>(i, cv::CC_STAT_TOP), area = stats.at<int>(i, cv::CC_STAT_AREA);
    const int bottom = top + bh - 1;
    if (bh >= 0.6 * bw && area >= 0.001 * w * h && bottom < h - 1) region[i] = ground[bottom];
  }
  cv::Mat1f p(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float r = region[labels(y, x)];
      p(y, x) = r > 0 ? std::max(r, ground[y]) : ground[y];
    }
  // 4. Edge-aware smoothing (domain transform) blends the edge pixels into their regions and keeps
  //    the depth steps on the photo's boundaries.
  return DomainTransformFilter(p, guide, 0.02 * std::max(w, h), 0.5);
}

SceneDepth GeometricDepthPrior::Estimate(const cv::Mat3b& image, const std::string& source) const {
  return MakeSceneDepth(InverseDepth(image), DepthKind::kInverse, 1.0, source + " (geometric depth prior)");
}

}  // namespace fa
