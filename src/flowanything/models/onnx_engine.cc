// ONNX models through OpenCV dnn (4.6): fine for small CNNs; it cannot import transformer graphs.
#include <mutex>

#include <opencv2/core/utils/logger.hpp>
#include <opencv2/dnn.hpp>

#include "flowanything/models/inference_engine.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

// OpenCV's own log lines would add to the one-line error; silence them while we load and run.
class QuietOpenCvLog {
 public:
  QuietOpenCvLog() : previous_(cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT)) {}
  ~QuietOpenCvLog() { cv::utils::logging::setLogLevel(previous_); }

 private:
  cv::utils::logging::LogLevel previous_;
};

// cv::setNumThreads is process-wide (and the generator keeps it at 1 so that OpenCV does not run
// beside its own pool): the model's count holds only for the duration of one forward pass.
class ScopedOpenCvThreads {
 public:
  explicit ScopedOpenCvThreads(int n) : previous_(cv::getNumThreads()) { cv::setNumThreads(n); }
  ~ScopedOpenCvThreads() { cv::setNumThreads(previous_); }

 private:
  int previous_;
};

class OnnxEngine : public InferenceEngine {
 public:
  OnnxEngine(const std::string& path, int threads) : InferenceEngine(path), threads_(std::max(1, threads)) {
    QuietOpenCvLog quiet;
    try {
      net_ = cv::dnn::readNetFromONNX(path);
    } catch (const cv::Exception& e) {
      throw FileError(path, "not a model OpenCV dnn can load as ONNX (" + FirstLine(e.err) + ")");
    }
    if (net_.empty()) throw FileError(path, "not a model OpenCV dnn can load as ONNX (empty network)");
    net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    output_names_ = net_.getUnconnectedOutLayersNames();
  }

  std::vector<Tensor> Run(const std::vector<Tensor>& inputs) const override {
    if (inputs.size() != 1) throw FileError(path(), "the ONNX engine takes one input tensor");
    const Tensor& in = inputs[0];
    std::vector<int> dims(in.shape.begin(), in.shape.end());
    cv::Mat blob(static_cast<int>(dims.size()), dims.data(), CV_32F, const_cast<float*>(in.values.data()));
    std::vector<cv::Mat> outs;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      QuietOpenCvLog quiet;
      ScopedOpenCvThreads scoped(threads_);
      try {
        net_.setInput(blob);
        net_.forward(outs, output_names_);
      } catch (const cv::Exception& e) {
        throw FileError(path(), "ONNX forward failed on a " + in.ShapeText() + " input (" + FirstLine(e.err) + ")");
      }
    }
    std::vector<Tensor> result;
    for (const cv::Mat& o : outs) {
      cv::Mat f;
      o.convertTo(f, CV_32F);
      if (!f.isContinuous()) f = f.clone();
      Tensor t;
      for (int i = 0; i < f.dims; ++i) t.shape.push_back(f.size[i]);
      t.values.assign(f.ptr<float>(), f.ptr<float>() + f.total());
      result.push_back(std::move(t));
    }
    return result;
  }
  EngineKind kind() const override { return EngineKind::kOnnx; }
  int threads() const override { return threads_; }

 private:
  int threads_;
  mutable std::mutex mutex_;
  mutable cv::dnn::Net net_;
  std::vector<std::string> output_names_;
};

}  // namespace

std::unique_ptr<InferenceEngine> LoadOnnxEngine(const std::string& path, int threads) {
  return std::make_unique<OnnxEngine>(path, threads);
}

}  // namespace fa
