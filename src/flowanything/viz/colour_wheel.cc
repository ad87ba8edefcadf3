#include "flowanything/viz/colour_wheel.h"

#include "flowanything/io/flow_io.h"

#include <cmath>
#include <numbers>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace fa {
namespace {

// The 55-colour wheel: RY 15, YG 6, GC 4, CB 11, BM 13, MR 6 (RGB), with the integer entries of
// Middlebury's colorcode.cpp (255*i/N truncated, as MATLAB's floor(255*(0:N-1)/N)).
std::vector<cv::Vec3f> MakeWheel() {
  std::vector<cv::Vec3f> w;
  const int ry = 15, yg = 6, gc = 4, cb = 11, bm = 13, mr = 6;
  for (int i = 0; i < ry; ++i) w.emplace_back(255, 255 * i / ry, 0);
  for (int i = 0; i < yg; ++i) w.emplace_back(255 - 255 * i / yg, 255, 0);
  for (int i = 0; i < gc; ++i) w.emplace_back(0, 255, 255 * i / gc);
  for (int i = 0; i < cb; ++i) w.emplace_back(0, 255 - 255 * i / cb, 255);
  for (int i = 0; i < bm; ++i) w.emplace_back(255 * i / bm, 0, 255);
  for (int i = 0; i < mr; ++i) w.emplace_back(255, 0, 255 - 255 * i / mr);
  return w;
}

}  // namespace

cv::Mat3b FlowToColour(const cv::Mat2f& flow, double max_flow, const cv::Mat1b& known) {
  static const std::vector<cv::Vec3f> wheel = MakeWheel();
  const int ncols = static_cast<int>(wheel.size());
  const cv::Mat1b flow_known = KnownFlowMask(flow);
  auto is_known = [&](int y, int x) { return (known.empty() || known(y, x)) && flow_known(y, x); };
  if (max_flow <= 0) {
    for (int y = 0; y < flow.rows; ++y)
      for (int x = 0; x < flow.cols; ++x)
        if (is_known(y, x)) max_flow = std::max(max_flow, static_cast<double>(std::hypot(flow(y, x)[0], flow(y, x)[1])));
  }
  const double norm = max_flow > 0 ? max_flow : 1;
  cv::Mat3b out(flow.size(), cv::Vec3b(0, 0, 0));
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x) {
      if (!is_known(y, x)) continue;
      const double u = flow(y, x)[0] / norm, v = flow(y, x)[1] / norm;
      const double rad = std::sqrt(u * u + v * v);
      const double a = std::atan2(-v, -u) / std::numbers::pi;
      const double fk = (a + 1) / 2 * (ncols - 1);
      const int k0 = static_cast<int>(std::floor(fk)), k1 = (k0 + 1) % ncols;
      const double f = fk - k0;
      cv::Vec3b px;
      for (int c = 0; c < 3; ++c) {
        double col = ((1 - f) * wheel[k0][c] + f * wheel[k1][c]) / 255.0;
        col = rad <= 1 ? 1 - rad * (1 - col) : col * 0.75;
        // Middlebury truncates 255 * col; the epsilon keeps values that are integers in exact
        // arithmetic (f = 0.5 between two entries) from dropping one level to rounding.
        px[2 - c] = static_cast<uchar>(std::floor(255 * col + 1e-9));  // RGB wheel -> BGR image
      }
      out(y, x) = px;
    }
  return out;
}

cv::Mat3b SampleSheet(const cv::Mat3b& img1, const cv::Mat3b& img2, const cv::Mat2f& flow, const cv::Mat1b& valid,
                      const cv::Mat1b& occ, const cv::Mat1b& hole) {
  const cv::Mat3b colour = FlowToColour(flow, 0, valid);
  // Masks in one picture: occ red, hole blue, invalid grey, on a dark copy of img1.
  cv::Mat3b masks = img1 * 0.35;
  for (int y = 0; y < masks.rows; ++y)
    for (int x = 0; x < masks.cols; ++x) {
      if (!valid(y, x)) masks(y, x) = {128, 128, 128};
      if (occ(y, x)) masks(y, x) = {40, 40, 230};
    }
  for (int y = 0; y < std::min(masks.rows, hole.rows); ++y)
    for (int x = 0; x < std::min(masks.cols, hole.cols); ++x)
      if (hole(y, x)) masks(y, x) = (masks(y, x) == cv::Vec3b(40, 40, 230)) ? cv::Vec3b(230, 40, 230) : cv::Vec3b(230, 90, 40);
  cv::Mat3b top, bottom, sheet;
  cv::hconcat(img1, img2, top);
  cv::hconcat(colour, masks, bottom);
  cv::vconcat(top, bottom, sheet);
  return sheet;
}

}  // namespace fa
