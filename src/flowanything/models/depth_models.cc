// Monocular depth networks: presets and the provider that runs them.
#include <cmath>
#include <filesystem>
#include <limits>

#include "flowanything/models/network_models.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

InputSpec ImageNet01(InputSpec s) {
  s.rgb = true;
  s.scale = 1.0 / 255;
  s.mean = {0.485, 0.456, 0.406};
  s.std = {0.229, 0.224, 0.225};
  return s;
}

std::vector<DepthPreset> MakeDepthPresets() {
  std::vector<DepthPreset> p;
  {
    // TCMonoDepth small net (../shared/data/models/README.md): 1x3x192x320 RGB in 0..255, not /255.
    DepthPreset d;
    d.name = "tcmonodepth";
    d.input.fit = InputSpec::Fit::kResize;
    d.input.width = 320;
    d.input.height = 192;
    d.input.rgb = true;
    d.input.scale = 1.0;
    d.output = DepthKind::kInverse;
    d.summary = "TCMonoDepth (ONNX): 320x192 RGB 0..255, relative inverse depth";
    p.push_back(d);
  }
  {
    // Depth-Anything V2 (DINOv2 ViT encoder, patch 14): ImageNet-normalised RGB in 0..1, relative
    // inverse depth out. Traced exports have a fixed size: 518x518 (37 patches) by default.
    DepthPreset d;
    d.name = "depth-anything-v2";
    d.input.fit = InputSpec::Fit::kResize;
    d.input.width = d.input.height = 518;
    d.input.multiple = 14;
    d.input = ImageNet01(d.input);
    d.output = DepthKind::kInverse;
    d.summary = "Depth-Anything V2 (TorchScript): 518x518 (NAME@WxH: multiples of 14) ImageNet RGB, relative inverse depth";
    p.push_back(d);
    // The same network with a shape-generic export: shorter side 518, both sides multiples of 14.
    d.name = "depth-anything-v2-dynamic";
    d.input.fit = InputSpec::Fit::kShortSide;
    d.input.short_side = 518;
    d.summary = "Depth-Anything V2, shape-generic export: shorter side 518, multiples of 14, relative inverse depth";
    p.push_back(d);
    // Metric Depth-Anything V2 (Hypersim / Virtual KITTI fine-tunes): metric depth in metres.
    d.name = "depth-anything-v2-metric";
    d.input.fit = InputSpec::Fit::kResize;
    d.input.width = d.input.height = 518;
    d.output = DepthKind::kDepth;
    d.summary = "Depth-Anything V2 metric (TorchScript): 518x518 ImageNet RGB, metric depth in metres";
    p.push_back(d);
  }
  return p;
}

}  // namespace

const std::vector<DepthPreset>& DepthPresets() {
  static const std::vector<DepthPreset> presets = MakeDepthPresets();
  return presets;
}

std::string DepthPresetNames() {
  std::string s;
  for (const DepthPreset& p : DepthPresets()) s += (s.empty() ? "" : ", ") + p.name;
  return s;
}

DepthPreset FindDepthPreset(const std::string& kind) {
  const size_t at = kind.find('@');
  const std::string name = kind.substr(0, at);
  for (DepthPreset p : DepthPresets()) {
    if (p.name != name) continue;
    if (at != std::string::npos) {
      int w = 0, h = 0;
      char tail = 0;
      if (std::sscanf(kind.c_str() + at + 1, "%dx%d%c", &w, &h, &tail) != 2 || w < 1 || h < 1 || w > 8192 || h > 8192)
        throw OptionError("depth_model_kind", " " + kind + ": expected NAME@WxH, e.g. " + name + "@686x518");
      const int m = std::max(1, p.input.multiple);
      if (w % m || h % m)
        throw OptionError("depth_model_kind", " " + kind + ": " + name + " needs sizes that are multiples of " + std::to_string(m));
      p.input.fit = InputSpec::Fit::kResize;
      p.input.width = w;
      p.input.height = h;
      p.name = kind;
    }
    return p;
  }
  throw OptionError("depth_model_kind", ": unknown kind '" + kind + "' (" + DepthPresetNames() + ")");
}

NetworkDepth::NetworkDepth(std::shared_ptr<const InferenceEngine> engine, DepthPreset preset)
    : engine_(std::move(engine)), preset_(std::move(preset)) {}

std::string NetworkDepth::Name() const {
  return preset_.name + ":" + std::filesystem::path(engine_->path()).filename().string();
}

cv::Mat1f NetworkDepth::Raw(const cv::Mat3b& image) const {
  const PreparedImage prep = PrepareImage(image, preset_.input);
  const std::vector<Tensor> out = engine_->Run({prep.tensor});
  if (out.empty()) throw FileError(engine_->path(), "depth model returned no tensor");
  return MapToSource(PlaneOf(out[0], engine_->path(), "depth model output"), prep);
}

SceneDepth NetworkDepth::Estimate(const cv::Mat3b& image, const std::string& source) const {
  cv::Mat1f raw = Raw(image);
  if (preset_.output == DepthKind::kInverse) {
    // Relative inverse depth is affine-free: shift it so that its minimum is positive (MakeSceneDepth
    // treats values <= 0 as missing), which leaves the DESIGN.md [min, max] -> [p_min, p_max] map as is.
    float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
    for (float v : raw)
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
    if (lo > hi) throw FileError(engine_->path(), "depth model output has no finite value on " + source);
    const float offset = (hi > lo ? (hi - lo) : 1.f) * 1e-3f - lo;
    for (float& v : raw)
      if (std::isfinite(v)) v += offset;
  }
  return MakeSceneDepth(raw, preset_.output, preset_.output_scale, source + " (depth model " + engine_->path() + ")");
}

}  // namespace fa
