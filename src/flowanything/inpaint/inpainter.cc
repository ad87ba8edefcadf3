#include "flowanything/inpaint/inpainter.h"

#include <opencv2/photo.hpp>

#include "flowanything/util/error.h"

namespace fa {
namespace {

class OpenCvInpainter : public Inpainter {
 public:
  OpenCvInpainter(int method, std::string name) : method_(method), name_(std::move(name)) {}
  cv::Mat3b Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f&) const override {
    if (cv::countNonZero(hole) == 0) return image.clone();
    cv::Mat3b filled;
    cv::inpaint(image, hole, filled, 3.0, method_);
    // cv::inpaint only writes hole pixels, but make the guarantee explicit.
    cv::Mat3b out = image.clone();
    filled.copyTo(out, hole);
    return out;
  }
  std::string Name() const override { return name_; }

 private:
  int method_;
  std::string name_;
};

}  // namespace

std::unique_ptr<Inpainter> MakeInpainter(const std::string& name) {
  if (name == "telea") return std::make_unique<OpenCvInpainter>(cv::INPAINT_TELEA, name);
  if (name == "ns") return std::make_unique<OpenCvInpainter>(cv::INPAINT_NS, name);
  throw Error("--inpaint: unknown inpainter '" + name + "' (telea, ns)");
}

}  // namespace fa
