#include "flowanything/cli/model_flags.h"

#include <opencv2/imgproc.hpp>

#include "flowanything/models/network_models.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

// A small synthetic photo every model is run on once at start-up: a bad model fails here, before
// anything is written.
cv::Mat3b CheckImage(int w, int h) {
  cv::Mat3b img(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img(y, x) = cv::Vec3b(uchar(40 + 3 * x), uchar(60 + 4 * y), uchar(200 - 2 * x));
  cv::rectangle(img, cv::Rect(w / 4, h / 3, w / 3, h / 2), cv::Scalar(20, 180, 90), cv::FILLED);
  return img;
}

// Runs `load`, turning any failure into one fa::Error line that names the flag and the model file.
template <typename F>
auto Checked(const std::string& flag, const std::string& path, F&& load) {
  try {
    return load();
  } catch (const std::exception& e) {
    const std::string what = FirstLine(e.what(), 400);
    throw Error(flag + ": " + (what.find(path) == std::string::npos ? path + ": " : "") + what);
  }
}

std::shared_ptr<const InferenceEngine> Engine(const std::string& path, int threads) {
  return std::shared_ptr<const InferenceEngine>(LoadEngine(path, threads));
}

}  // namespace

void AddModelFlags(CLI::App* g, ModelFlags* f) {
  g->add_option("--depth-model", f->depth_model,
                "Depth network for photos without a depth file: .onnx (OpenCV dnn) or TorchScript .pt (docs/models.md)");
  g->add_option("--depth-model-kind", f->depth_model_kind,
                "What the depth network expects and outputs: " + DepthPresetNames() + " (NAME@WxH: a fixed input size)");
  g->add_option("--seg-model", f->seg_model,
                "Instance segmentation TorchScript model for --objects without masks: returns (masks, scores) or a label image");
  g->add_option("--seg-model-kind", f->seg_model_kind, "Its input convention: " + SegPresetNames());
  g->add_option("--seg-score", f->seg_score_threshold, "Smallest score of a kept mask")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  g->add_option("--seg-min-area", f->seg_min_area, "Smallest kept instance as a share of the image")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  g->add_option("--inpaint-model", f->inpaint_model,
                "Inpainting TorchScript model (LaMa big-lama.pt convention); replaces --inpaint");
  g->add_option("--mpi-model", f->mpi_model,
                "Network MPI TorchScript model (AdaMPI-style: image, disparity, planes -> colour, density); replaces the built-in MPI");
  g->add_option("--model-threads", f->model_threads, "Threads for model inference (0 = the run's --threads)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

Models LoadModels(const ModelFlags& f, int threads) {
  const int t = f.model_threads > 0 ? f.model_threads : std::max(1, threads);
  Models m;
  if (!f.depth_model.empty()) {
    if (f.depth_model_kind.empty())
      throw Error("--depth-model " + f.depth_model + ": needs --depth-model-kind (" + DepthPresetNames() + ")");
    const DepthPreset preset = FindDepthPreset(f.depth_model_kind);
    m.depth = Checked("--depth-model", f.depth_model, [&] {
      auto d = std::make_shared<const NetworkDepth>(Engine(f.depth_model, t), preset);
      d->Estimate(CheckImage(64, 48), "start-up check");
      return std::shared_ptr<const DepthProvider>(d);
    });
  } else {
    if (!f.depth_model_kind.empty()) throw Error("--depth-model-kind needs --depth-model");
    m.depth = std::make_shared<const GeometricDepthPrior>();
  }
  if (!f.seg_model.empty()) {
    if (f.seg_model_kind.empty())
      throw Error("--seg-model " + f.seg_model + ": needs --seg-model-kind (" + SegPresetNames() + ")");
    const SegPreset preset = FindSegPreset(f.seg_model_kind);
    SegOptions o;
    o.score_threshold = f.seg_score_threshold;
    o.min_area = f.seg_min_area;
    m.segments = Checked("--seg-model", f.seg_model, [&] {
      auto s = std::make_shared<const NetworkSegmenter>(Engine(f.seg_model, t), preset, o);
      const cv::Mat3b img = CheckImage(64, 48);
      if (s->Segment(img, "start-up check").size() != img.size())
        throw FileError(f.seg_model, "segmentation is not the image's size");
      return std::shared_ptr<const InstanceProvider>(s);
    });
  } else if (!f.seg_model_kind.empty()) {
    throw Error("--seg-model-kind needs --seg-model");
  }
  if (!f.inpaint_model.empty()) {
    m.inpainter = Checked("--inpaint-model", f.inpaint_model, [&] {
      auto p = std::make_shared<const NetworkInpainter>(Engine(f.inpaint_model, t));
      const cv::Mat3b img = CheckImage(44, 30);
      cv::Mat1b hole(img.size(), uchar(0));
      hole(cv::Rect(10, 8, 12, 9)).setTo(1);
      p->Fill(img, hole, cv::Mat1f(img.size(), 1.f));
      return std::shared_ptr<const Inpainter>(p);
    });
  }
  if (!f.mpi_model.empty()) {
    m.mpi = Checked("--mpi-model", f.mpi_model, [&] {
      auto p = std::make_shared<const NetworkMpi>(Engine(f.mpi_model, t));
      const cv::Mat3b img = CheckImage(44, 30);
      SceneDepth depth;
      depth.disparity = cv::Mat1f(img.size(), 0.5f);
      depth.p_min = kRelativePMin;
      depth.p_max = kRelativePMax;
      const Mpi mpi = p->Build(img, depth, PlaneDepthsUniformInDisparity(4, depth.p_min, depth.p_max));
      if (mpi.width != img.cols || mpi.height != img.rows || mpi.planes.size() != 4)
        throw FileError(f.mpi_model, "MPI is not the image's size");
      return std::shared_ptr<const MpiProvider>(p);
    });
  }
  return m;
}

}  // namespace fa
