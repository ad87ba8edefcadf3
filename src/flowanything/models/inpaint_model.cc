// A network inpainter (LaMa big-lama.pt convention) behind the Inpainter interface.
#include <filesystem>

#include "flowanything/models/network_models.h"
#include "flowanything/util/error.h"

namespace fa {

NetworkInpainter::NetworkInpainter(std::shared_ptr<const InferenceEngine> engine, int multiple)
    : engine_(std::move(engine)) {
  spec_.fit = InputSpec::Fit::kPad;
  spec_.multiple = multiple;
  spec_.rgb = true;
  spec_.scale = 1.0 / 255;
}

std::string NetworkInpainter::Name() const {
  return "model:" + std::filesystem::path(engine_->path()).filename().string();
}

cv::Mat3b NetworkInpainter::Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f&) const {
  if (hole.size() != image.size()) throw Error("inpainting: hole mask and image sizes differ");
  cv::Mat3b out = image.clone();
  if (cv::countNonZero(hole) == 0) return out;
  const PreparedImage prep = PrepareImage(image, spec_);
  cv::Mat1f mask;
  cv::Mat1b inside = hole != 0;
  inside.convertTo(mask, CV_32F, 1.0 / 255);
  const Tensor mask_tensor = PrepareMap(mask, spec_, prep, /*nearest=*/true);
  const std::vector<Tensor> result = engine_->Run({prep.tensor, mask_tensor});
  const std::string& model = engine_->path();
  if (result.empty()) throw FileError(model, "inpainting model returned no tensor");
  const Tensor& t = result[0];
  const int w = prep.tensor_size.width, h = prep.tensor_size.height;
  if (!(t.Dims() == 4 && t.shape[0] == 1 && t.shape[1] == 3 && t.shape[2] == h && t.shape[3] == w) &&
      !(t.Dims() == 3 && t.shape[0] == 3 && t.shape[1] == h && t.shape[2] == w))
    throw FileError(model, "inpainting output has shape " + t.ShapeText() + ", expected 1x3x" + std::to_string(h) + "x" +
                               std::to_string(w) + " (the padded input size)");
  const size_t plane = static_cast<size_t>(w) * h;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      if (!hole(y, x)) continue;
      const size_t i = static_cast<size_t>(y) * w + x;
      cv::Vec3b& px = out(y, x);
      for (int c = 0; c < 3; ++c) px[2 - c] = cv::saturate_cast<uchar>(t.values[c * plane + i] * 255.f);  // RGB -> BGR
    }
  return out;
}

}  // namespace fa
