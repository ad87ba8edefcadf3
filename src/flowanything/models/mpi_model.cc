// A network MPI (AdaMPI-style: image and disparity -> per-plane colour and density).
#include <algorithm>
#include <filesystem>

#include "flowanything/models/network_models.h"
#include "flowanything/util/error.h"

namespace fa {

NetworkMpi::NetworkMpi(std::shared_ptr<const InferenceEngine> engine, int multiple) : engine_(std::move(engine)) {
  spec_.fit = InputSpec::Fit::kPad;
  spec_.multiple = multiple;
  spec_.rgb = true;
  spec_.scale = 1.0 / 255;
}

std::string NetworkMpi::Name() const { return "model:" + std::filesystem::path(engine_->path()).filename().string(); }

Mpi NetworkMpi::Build(const cv::Mat3b& image, const SceneDepth& depth, const std::vector<float>& plane_depths) const {
  const std::string& model = engine_->path();
  if (depth.disparity.size() != image.size()) throw Error("network MPI: image and depth sizes differ");
  int n = static_cast<int>(plane_depths.size());
  const PreparedImage prep = PrepareImage(image, spec_);
  const float p_max = static_cast<float>(depth.p_max);
  const Tensor disparity = PrepareMap(depth.disparity / p_max, spec_, prep);
  Tensor planes({1, n});
  for (int i = 0; i < n; ++i) planes.values[i] = 1.f / plane_depths[i] / p_max;
  const std::vector<Tensor> out = engine_->Run({prep.tensor, disparity, planes});
  const int w = prep.tensor_size.width, h = prep.tensor_size.height;
  const size_t px = static_cast<size_t>(w) * h;
  auto describe = [&] {
    std::string got;
    for (const Tensor& t : out) got += (got.empty() ? "" : ", ") + t.ShapeText();
    return "MPI model output has shape " + (got.empty() ? std::string("(none)") : got) + ", expected (colour 1xNx3x" +
           std::to_string(h) + "x" + std::to_string(w) + ", density 1xNx1x" + std::to_string(h) + "x" + std::to_string(w) +
           ") or one 1xNx4x" + std::to_string(h) + "x" + std::to_string(w) +
           " tensor, then optionally the N plane disparities (N = " + std::to_string(n) + " without them)";
  };
  // Planes: (colour, density) or one tensor with both; N from the colour tensor.
  const float* colour = nullptr;
  const float* density = nullptr;
  size_t colour_stride = 0, density_stride = 0;  // floats per plane
  size_t next = 0;
  const int64_t np = out.empty() || out[0].Dims() != 5 ? 0 : out[0].shape[1];
  if (np > 0 && out[0].shape == std::vector<int64_t>{1, np, 4, h, w}) {
    colour = out[0].values.data();
    density = colour + 3 * px;
    colour_stride = density_stride = 4 * px;
    next = 1;
  } else if (np > 0 && out.size() >= 2 && out[0].shape == std::vector<int64_t>{1, np, 3, h, w} &&
             (out[1].shape == std::vector<int64_t>{1, np, 1, h, w} || out[1].shape == std::vector<int64_t>{1, np, h, w})) {
    colour = out[0].values.data();
    density = out[1].values.data();
    colour_stride = 3 * px;
    density_stride = px;
    next = 2;
  } else {
    throw FileError(model, describe());
  }
  // The model's own plane disparities (AdaMPI's adaptive planes), divided by p_max like the inputs;
  // else the run's planes.
  std::vector<float> depths = plane_depths;
  if (next < out.size()) {
    const Tensor& d = out[next];
    if (static_cast<int64_t>(d.values.size()) != np) throw FileError(model, describe());
    depths.resize(np);
    for (int64_t i = 0; i < np; ++i) {
      const float plane_disparity = d.values[i] * p_max;
      if (!(plane_disparity > 0) || (i > 0 && !(d.values[i] < d.values[i - 1])))
        throw FileError(model, "MPI model plane disparities must be positive and decrease front to back");
      depths[i] = 1.f / plane_disparity;
    }
  } else if (np != n) {
    throw FileError(model, describe());
  }
  n = static_cast<int>(np);
  std::vector<cv::Mat> colours(n), densities(n);
  const cv::Rect roi(0, 0, image.cols, image.rows);  // kPad without max_side: the content is the source
  for (int i = 0; i < n; ++i) {
    const float* c = colour + i * colour_stride;
    cv::Mat3f bgr(h, w);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const size_t k = static_cast<size_t>(y) * w + x;
        bgr(y, x) = cv::Vec3f(std::clamp(c[2 * px + k], 0.f, 1.f), std::clamp(c[px + k], 0.f, 1.f), std::clamp(c[k], 0.f, 1.f)) * 255.f;
      }
    colours[i] = bgr(roi).clone();
    densities[i] = cv::Mat1f(h, w, const_cast<float*>(density + i * density_stride))(roi).clone();
  }
  return MpiFromDensity(colours, densities, depths);
}

}  // namespace fa
