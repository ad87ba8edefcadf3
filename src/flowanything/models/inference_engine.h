#pragma once
// One interface for running exported networks: ONNX through OpenCV dnn and TorchScript through
// LibTorch. An engine maps float tensors in to float tensors out; everything a model needs from
// an image (size, normalisation, channel order) is declared in an InputSpec by the model's preset
// and applied here, never guessed. No torch header is included anywhere but torchscript_engine.cc.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowanything/util/error.h"

namespace fa {

// A dense float tensor, row-major (the last index fastest).
struct Tensor {
  std::vector<int64_t> shape;
  std::vector<float> values;

  Tensor() = default;
  explicit Tensor(std::vector<int64_t> s) : shape(std::move(s)), values(Count(shape), 0.f) {}
  static size_t Count(const std::vector<int64_t>& s) {
    size_t n = 1;
    for (int64_t d : s) n *= static_cast<size_t>(d < 0 ? 0 : d);
    return n;
  }
  int Dims() const { return static_cast<int>(shape.size()); }
  int64_t Dim(int i) const { return shape[i < 0 ? shape.size() + i : i]; }
  // "1x3x192x320"; "scalar" for rank 0
  std::string ShapeText() const {
    if (shape.empty()) return "scalar";
    std::string s;
    for (size_t i = 0; i < shape.size(); ++i) {
      if (i) s.push_back('x');
      s.append(std::to_string(shape[i]));
    }
    return s;
  }
};

enum class EngineKind { kOnnx, kTorchScript };
const char* EngineKindName(EngineKind kind);  // "onnx" | "torchscript"
// By file name: .onnx -> ONNX; .pt .pth .ptl .pts .jit .torchscript -> TorchScript. Otherwise
// throws fa::Error naming the file.
EngineKind EngineKindForPath(const std::string& path);

class InferenceEngine {
 public:
  virtual ~InferenceEngine() = default;
  // Runs the model's forward on `inputs` (in order) and returns every output tensor (a tuple or
  // list output is flattened in order). Throws fa::Error naming the model on failure. Calls are
  // serialised per engine, so one engine may be shared by threads.
  virtual std::vector<Tensor> Run(const std::vector<Tensor>& inputs) const = 0;
  virtual EngineKind kind() const = 0;
  virtual int threads() const = 0;
  const std::string& path() const { return path_; }

 protected:
  explicit InferenceEngine(std::string path) : path_(std::move(path)) {}

 private:
  std::string path_;
};

// Loads the model file once (the engine by file name, see EngineKindForPath) with `threads`
// intra-op threads (at least 1). Missing or unreadable files, files that are not models of that
// kind, and TorchScript without LibTorch in the build throw fa::Error naming the file, one line.
std::unique_ptr<InferenceEngine> LoadEngine(const std::string& path, int threads);
std::unique_ptr<InferenceEngine> LoadOnnxEngine(const std::string& path, int threads);
std::unique_ptr<InferenceEngine> LoadTorchScriptEngine(const std::string& path, int threads);

// True when this build has LibTorch (FLOWANYTHING_WITH_TORCH).
bool HaveTorch();

// For tests and tools: compiles TorchScript `source` (one or more `def` methods, `forward` among
// them, written against `self`) into a module and saves it to `path`. Throws without LibTorch.
void SaveTorchScriptModule(const std::string& source, const std::string& path);

// How an image becomes a model's input tensor.
struct InputSpec {
  enum class Fit {
    kResize,      // resize to exactly `width` x `height`
    kShortSide,   // keep the aspect ratio, shorter side = `short_side`, both sides rounded to `multiple`
    kPad,         // keep the size, pad right and bottom (edge replicate) up to the next `multiple`
  };
  Fit fit = Fit::kPad;
  int width = 0, height = 0;  // kResize
  int short_side = 0;         // kShortSide
  int multiple = 1;           // kShortSide, kPad; kResize sizes must already be multiples
  int max_side = 0;           // kPad: first shrink (keeping aspect) so the longer side <= max_side; 0 = no limit
  bool rgb = true;            // channel order of the tensor: RGB (true) or BGR
  double scale = 1.0 / 255;   // pixel value (0..255) times scale ...
  cv::Scalar mean{0, 0, 0};   // ... minus mean, over std, per tensor channel (in the tensor's order)
  cv::Scalar std{1, 1, 1};
};

// An image made into a 1x3xHxW tensor, with what is needed to map outputs back.
struct PreparedImage {
  Tensor tensor;
  cv::Size source;   // the photo's size
  cv::Size content;  // the photo's size inside the tensor (after any resize)
  cv::Size tensor_size;  // W x H of the tensor (content plus padding)
};

// image: 8-bit BGR.
PreparedImage PrepareImage(const cv::Mat3b& image, const InputSpec& spec);
// A one-channel map, already resized/padded like the image, as a 1x1xHxW tensor (no normalisation).
Tensor PrepareMap(const cv::Mat1f& map, const InputSpec& spec, const PreparedImage& like, bool nearest = false);

// The H x W map held by `t` (shape HxW, 1xHxW or 1x1xHxW, or any shape with one H x W plane) as a
// cv::Mat1f, without mapping back. Throws fa::Error naming `model` when the shape is not that.
cv::Mat1f PlaneOf(const Tensor& t, const std::string& model, const std::string& what);
// A tensor map on the model's grid (tensor_size, or any size: it is scaled to tensor_size first)
// cropped to the content and resized to the source size. nearest: for labels and masks.
cv::Mat1f MapToSource(const cv::Mat1f& map, const PreparedImage& prep, bool nearest = false);


}  // namespace fa
