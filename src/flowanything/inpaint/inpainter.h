#pragma once
// Filling target pixels that nothing covers. One interface for every method; an inpainter changes
// hole pixels only.
#include <memory>
#include <string>

#include <opencv2/core.hpp>

namespace fa {

class Inpainter {
 public:
  virtual ~Inpainter() = default;
  // image: 8-bit BGR; hole: 1 where to fill; target_depth: the rendered depth (0 in holes).
  virtual cv::Mat3b Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f& target_depth) const = 0;
  virtual std::string Name() const = 0;
};

// "pullpush" (fast pyramid fill, the default) | "telea" | "ns" (OpenCV's Telea and Navier-Stokes).
std::unique_ptr<Inpainter> MakeInpainter(const std::string& name);

}  // namespace fa
