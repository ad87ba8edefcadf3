#include "flowanything/models/model_set.h"

#include <algorithm>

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

// Runs `load`, turning any failure into one fa::OptionError line that names the field and the
// model file.
template <typename F>
auto Checked(const char* field, const std::string& path, F&& load) {
  try {
    return load();
  } catch (const std::exception& e) {
    const std::string what = FirstLine(e.what(), 400);
    throw OptionError(field, ": " + (what.find(path) == std::string::npos ? path + ": " : "") + what);
  }
}

std::shared_ptr<const InferenceEngine> Engine(const std::string& path, int threads) {
  return std::shared_ptr<const InferenceEngine>(LoadEngine(path, threads));
}

}  // namespace

void ModelSpec::Check() const {
  if (!depth_model_kind.empty() && depth_model.empty()) throw OptionError("depth_model_kind", " is given without a depth model");
  if (!seg_model_kind.empty() && seg_model.empty()) throw OptionError("seg_model_kind", " is given without a segmentation model");
  if (!(seg_score >= 0 && seg_score <= 1)) throw OptionError("seg_score", ": must be in 0..1");
  if (!(seg_min_area >= 0 && seg_min_area <= 1)) throw OptionError("seg_min_area", ": must be in 0..1 (a share of the image)");
  if (model_threads < 0 || model_threads > 4096)
    throw OptionError("model_threads", ": must be in 0..4096 (0: the run's threads), got " + std::to_string(model_threads));
}

ModelSet LoadModels(const ModelSpec& f, int threads) {
  f.Check();
  const int t = f.model_threads > 0 ? f.model_threads : std::max(1, threads);
  ModelSet m;
  if (!f.depth_model.empty()) {
    if (f.depth_model_kind.empty())
      throw OptionError("depth_model", " " + f.depth_model + ": its kind must be given too (" + DepthPresetNames() + ")");
    const DepthPreset preset = FindDepthPreset(f.depth_model_kind);
    m.depth = Checked("depth_model", f.depth_model, [&] {
      auto d = std::make_shared<const NetworkDepth>(Engine(f.depth_model, t), preset);
      d->Estimate(CheckImage(64, 48), "start-up check");
      return std::shared_ptr<const DepthProvider>(d);
    });
  } else {
    m.depth = std::make_shared<const GeometricDepthPrior>();
    m.depth_is_prior = true;
  }
  if (!f.seg_model.empty()) {
    if (f.seg_model_kind.empty())
      throw OptionError("seg_model", " " + f.seg_model + ": its kind must be given too (" + SegPresetNames() + ")");
    const SegPreset preset = FindSegPreset(f.seg_model_kind);
    SegOptions o;
    o.score_threshold = f.seg_score;
    o.min_area = f.seg_min_area;
    m.segments = Checked("seg_model", f.seg_model, [&] {
      auto s = std::make_shared<const NetworkSegmenter>(Engine(f.seg_model, t), preset, o);
      const cv::Mat3b img = CheckImage(64, 48);
      if (s->Segment(img, "start-up check").size() != img.size())
        throw FileError(f.seg_model, "segmentation is not the image's size");
      return std::shared_ptr<const InstanceProvider>(s);
    });
  }
  if (!f.inpaint_model.empty()) {
    m.inpainter = Checked("inpaint_model", f.inpaint_model, [&] {
      auto p = std::make_shared<const NetworkInpainter>(Engine(f.inpaint_model, t));
      const cv::Mat3b img = CheckImage(44, 30);
      cv::Mat1b hole(img.size(), uchar(0));
      hole(cv::Rect(10, 8, 12, 9)).setTo(1);
      p->Fill(img, hole, cv::Mat1f(img.size(), 1.f));
      return std::shared_ptr<const Inpainter>(p);
    });
  }
  if (!f.mpi_model.empty()) {
    m.mpi = Checked("mpi_model", f.mpi_model, [&] {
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
