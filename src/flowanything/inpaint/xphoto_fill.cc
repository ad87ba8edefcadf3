// OpenCV contrib's xphoto frequency-selective reconstruction behind the Inpainter interface, for
// comparison (docs/realism.md: slower and worse than "layered" here; xphoto's shift-map method took
// 27 s per view and damaged the view, so it is not offered).
#include <opencv2/imgproc.hpp>
#include <opencv2/xphoto/inpainting.hpp>

#include "flowanything/inpaint/inpainter.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

class XphotoInpainter : public Inpainter {
 public:
  XphotoInpainter(int method, std::string name) : method_(method), name_(std::move(name)) {}
  cv::Mat3b Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f&) const override {
    if (cv::countNonZero(hole) == 0) return image.clone();
    const cv::Mat1b valid = hole == 0;  // xphoto: nonzero = known
    cv::Mat3b filled;
    cv::xphoto::inpaint(image, valid, filled, method_);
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

std::unique_ptr<Inpainter> MakeXphotoInpainter(const std::string& name) {
  if (name == "fsr-fast") return std::make_unique<XphotoInpainter>(cv::xphoto::INPAINT_FSR_FAST, name);
  throw OptionError("inpaint", ": unknown xphoto method '" + name + "' (fsr-fast)");
}

}  // namespace fa
