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

// "pullpush" (fast pyramid fill, the default) | "telea" | "ns" (OpenCV's Telea and Navier-Stokes) |
// "depth" (pull-push from the far side of each hole's border only).
std::unique_ptr<Inpainter> MakeInpainter(const std::string& name);
std::unique_ptr<Inpainter> MakeDepthAwareInpainter();

// Pull-push (Gortler et al. 1996): every pixel where known == 0 gets a smooth fill from the
// known pixels, coarse to fine. Known pixels come back unchanged.
cv::Mat3b PullPushFill(const cv::Mat3b& image, const cv::Mat1b& known);

// The pixels a depth-aware fill may take colour from: everything outside the holes except, for a
// hole whose border spans a depth step (far/near > 1.1), the pixels nearer than the midpoint of the
// border's depth range within one hole size of the hole. target_depth: 0 = unknown.
cv::Mat1b FarSideSources(const cv::Mat1b& hole, const cv::Mat1f& target_depth);

}  // namespace fa
