#include "flowanything/models/inference_engine.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "flowanything/util/error.h"
#include "flowanything/util/path.h"

namespace fa {


const char* EngineKindName(EngineKind kind) { return kind == EngineKind::kOnnx ? "onnx" : "torchscript"; }

EngineKind EngineKindForPath(const std::string& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".onnx") return EngineKind::kOnnx;
  if (ext == ".pt" || ext == ".pth" || ext == ".ptl" || ext == ".pts" || ext == ".jit" || ext == ".torchscript")
    return EngineKind::kTorchScript;
  throw FileError(path, "unknown model file type '" + ext +
                            "' (.onnx for OpenCV dnn; .pt, .pth, .ptl, .pts, .jit or .torchscript for TorchScript)");
}

std::unique_ptr<InferenceEngine> LoadEngine(const std::string& path, int threads) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw FileError(path, "model file does not exist");
  if (std::filesystem::is_directory(path, ec)) throw FileError(path, "is a folder, not a model file");
  const EngineKind kind = EngineKindForPath(path);
  return kind == EngineKind::kOnnx ? LoadOnnxEngine(path, threads) : LoadTorchScriptEngine(path, threads);
}



namespace {

int RoundToMultiple(double v, int multiple) {
  return std::max(multiple, static_cast<int>(std::lround(v / multiple)) * multiple);
}
int CeilToMultiple(int v, int multiple) { return (v + multiple - 1) / multiple * multiple; }

cv::Mat ResizeTo(const cv::Mat& m, cv::Size size, bool nearest) {
  if (m.size() == size) return m;
  cv::Mat out;
  const bool shrink = size.width <= m.cols && size.height <= m.rows;
  cv::resize(m, out, size, 0, 0, nearest ? cv::INTER_NEAREST : (shrink ? cv::INTER_AREA : cv::INTER_LINEAR));
  return out;
}

// Pads right and bottom by mirroring (as LaMa's symmetric padding), or by replicating the edge
// where the image is too small to mirror.
cv::Mat PadTo(const cv::Mat& m, cv::Size size) {
  const int dx = size.width - m.cols, dy = size.height - m.rows;
  if (dx == 0 && dy == 0) return m;
  const int border = (dx < m.cols && dy < m.rows) ? cv::BORDER_REFLECT : cv::BORDER_REPLICATE;
  cv::Mat out;
  cv::copyMakeBorder(m, out, 0, dy, 0, dx, border);
  return out;
}

}  // namespace

PreparedImage PrepareImage(const cv::Mat3b& image, const InputSpec& spec) {
  if (image.empty()) throw Error("PrepareImage: empty image");
  const int multiple = std::max(1, spec.multiple);
  PreparedImage p;
  p.source = image.size();
  cv::Mat3b fitted;
  switch (spec.fit) {
    case InputSpec::Fit::kResize:
      if (spec.width <= 0 || spec.height <= 0) throw Error("InputSpec: kResize needs width and height");
      p.content = p.tensor_size = {spec.width, spec.height};
      fitted = ResizeTo(image, p.content, false);
      break;
    case InputSpec::Fit::kShortSide: {
      const double s = static_cast<double>(spec.short_side) / std::min(image.cols, image.rows);
      int w = RoundToMultiple(image.cols * s, multiple), h = RoundToMultiple(image.rows * s, multiple);
      // The shorter side reaches at least short_side (Depth-Anything's "lower_bound").
      if (image.cols <= image.rows) w = std::max(w, CeilToMultiple(spec.short_side, multiple));
      else h = std::max(h, CeilToMultiple(spec.short_side, multiple));
      p.content = p.tensor_size = {w, h};
      fitted = ResizeTo(image, p.content, false);
      break;
    }
    case InputSpec::Fit::kPad: {
      fitted = image;
      if (spec.max_side > 0 && std::max(image.cols, image.rows) > spec.max_side) {
        const double s = static_cast<double>(spec.max_side) / std::max(image.cols, image.rows);
        fitted = ResizeTo(image, {std::max(1, static_cast<int>(std::lround(image.cols * s))),
                                  std::max(1, static_cast<int>(std::lround(image.rows * s)))}, false);
      }
      p.content = fitted.size();
      p.tensor_size = {CeilToMultiple(fitted.cols, multiple), CeilToMultiple(fitted.rows, multiple)};
      fitted = PadTo(fitted, p.tensor_size);
      break;
    }
  }
  const int w = p.tensor_size.width, h = p.tensor_size.height;
  p.tensor = Tensor({1, 3, h, w});
  float* out = p.tensor.values.data();
  const size_t plane = static_cast<size_t>(w) * h;
  for (int c = 0; c < 3; ++c) {
    const int src = spec.rgb ? 2 - c : c;  // the image is BGR
    const float scale = static_cast<float>(spec.scale / spec.std[c]);
    const float offset = static_cast<float>(-spec.mean[c] / spec.std[c]);
    float* dst = out + c * plane;
    for (int y = 0; y < h; ++y) {
      const cv::Vec3b* row = fitted.ptr<cv::Vec3b>(y);
      for (int x = 0; x < w; ++x) dst[y * w + x] = row[x][src] * scale + offset;
    }
  }
  return p;
}

Tensor PrepareMap(const cv::Mat1f& map, const InputSpec&, const PreparedImage& like, bool nearest) {
  cv::Mat1f m = ResizeTo(map, like.content, nearest);
  m = PadTo(m, like.tensor_size);
  Tensor t({1, 1, m.rows, m.cols});
  for (int y = 0; y < m.rows; ++y) std::copy(m[y], m[y] + m.cols, t.values.data() + static_cast<size_t>(y) * m.cols);
  return t;
}

cv::Mat1f PlaneOf(const Tensor& t, const std::string& model, const std::string& what) {
  int spatial = 0;
  for (int i = 0; i + 2 < t.Dims(); ++i)
    if (t.shape[i] != 1) ++spatial;
  if (t.Dims() < 2 || spatial > 0 || t.Dim(-1) < 1 || t.Dim(-2) < 1)
    throw FileError(model, what + " has shape " + t.ShapeText() + ", expected one H x W map (HxW, 1xHxW or 1x1xHxW)");
  const int h = static_cast<int>(t.Dim(-2)), w = static_cast<int>(t.Dim(-1));
  cv::Mat1f m(h, w);
  std::copy(t.values.begin(), t.values.end(), m.ptr<float>(0));
  return m;
}

cv::Mat1f MapToSource(const cv::Mat1f& map, const PreparedImage& prep, bool nearest) {
  cv::Mat1f m = ResizeTo(map, prep.tensor_size, nearest);
  m = m(cv::Rect(0, 0, prep.content.width, prep.content.height));
  return ResizeTo(m, prep.source, nearest).clone();
}

}  // namespace fa
