#pragma once
// Learned models behind the generator's interfaces (providers.h, inpainter.h), run by an
// InferenceEngine. Each model family has presets that declare how an image becomes the model's
// input and what its output means; docs/models.md gives the exact export for each.
#include <memory>
#include <string>
#include <vector>

#include "flowanything/depth/scene_depth.h"
#include "flowanything/inpaint/inpainter.h"
#include "flowanything/models/inference_engine.h"
#include "flowanything/models/providers.h"

namespace fa {

// ---- Depth: image -> one map, fed to MakeSceneDepth exactly like a depth file (DESIGN.md 2).
struct DepthPreset {
  std::string name;
  InputSpec input;
  DepthKind output = DepthKind::kInverse;  // kInverse: relative inverse depth (larger = nearer)
  double output_scale = 1.0;               // output times this = metric depth / disparity
  std::string summary;                     // one line for --help and errors
};
const std::vector<DepthPreset>& DepthPresets();
// "NAME" or "NAME@WxH" (a fixed input size instead of the preset's, e.g. for a model traced at that
// size; both sides must be multiples of the preset's multiple). Throws fa::Error listing the names.
DepthPreset FindDepthPreset(const std::string& kind);
std::string DepthPresetNames();  // "tcmonodepth, depth-anything-v2, ..."

class NetworkDepth : public DepthProvider {
 public:
  NetworkDepth(std::shared_ptr<const InferenceEngine> engine, DepthPreset preset);
  SceneDepth Estimate(const cv::Mat3b& image, const std::string& source) const override;
  // The model's output on the source grid, before MakeSceneDepth.
  cv::Mat1f Raw(const cv::Mat3b& image) const;
  std::string Name() const override;

 private:
  std::shared_ptr<const InferenceEngine> engine_;
  DepthPreset preset_;
};

// ---- Instance segmentation. TorchScript contract: forward(image 1x3xHxW) returns either
// (masks, scores): masks N x H x W (or N x 1 x H x W) in 0..1 (or 0/1), scores N; or one label image
// H x W (1xHxW, 1x1xHxW): 0 = background, k > 0 = instance k.
struct SegPreset {
  std::string name;
  InputSpec input;
  std::string summary;
};
const std::vector<SegPreset>& SegPresets();
SegPreset FindSegPreset(const std::string& kind);
std::string SegPresetNames();

struct SegOptions {
  double score_threshold = 0.5;  // masks with a lower score are dropped
  double min_area = 0.005;       // instances smaller than this share of the image are dropped
  double mask_threshold = 0.5;   // mask value at or above this = inside
};

class NetworkSegmenter : public InstanceProvider {
 public:
  NetworkSegmenter(std::shared_ptr<const InferenceEngine> engine, SegPreset preset, SegOptions options);
  cv::Mat1i Segment(const cv::Mat3b& image, const std::string& source) const override;
  std::string Name() const override;

 private:
  std::shared_ptr<const InferenceEngine> engine_;
  SegPreset preset_;
  SegOptions options_;
};

// Masks with scores -> an instance image: masks at or above the score threshold in decreasing score
// order, each pixel to the best-scoring mask that covers it, instances below min_area dropped,
// ids 1..n in decreasing score. Exposed for tests.
cv::Mat1i InstancesFromMasks(const std::vector<cv::Mat1f>& masks, const std::vector<float>& scores,
                             const SegOptions& options);
// A label image: labels <= 0 are background, regions below min_area dropped, ids renumbered 1..n
// by decreasing area.
cv::Mat1i InstancesFromLabels(const cv::Mat1f& labels, const SegOptions& options);

// ---- Inpainting, LaMa big-lama.pt convention: forward(image 1x3xHxW RGB 0..1, mask 1x1xHxW 1 = hole)
// -> 1x3xHxW RGB 0..1, H and W padded (mirrored) to multiples of 8. Only hole pixels change.
class NetworkInpainter : public Inpainter {
 public:
  NetworkInpainter(std::shared_ptr<const InferenceEngine> engine, int multiple = 8);
  cv::Mat3b Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f& target_depth) const override;
  std::string Name() const override;

 private:
  std::shared_ptr<const InferenceEngine> engine_;
  InputSpec spec_;
};

// ---- Network MPI, AdaMPI-style: forward(image 1x3xHxW RGB 0..1, disparity 1x1xHxW, planes 1xN)
// -> (colour 1xSx3xHxW RGB 0..1, density 1xSx1xHxW) or one 1xSx4xHxW tensor (colour, density),
// optionally followed by the model's own S plane disparities (AdaMPI's adaptive planes, front to
// back); without them S must be N and the planes are the run's. Disparities are divided by the
// scene's p_max (so in (0, 1], 1 = nearest), in and out. Sizes are padded (mirrored) to multiples of
// `multiple`. Opacity A_n = 1 - exp(-delta_n sigma_n) (DESIGN.md 3, MpiFromDensity).
class NetworkMpi : public MpiProvider {
 public:
  NetworkMpi(std::shared_ptr<const InferenceEngine> engine, int multiple = 32);
  Mpi Build(const cv::Mat3b& image, const SceneDepth& depth, const std::vector<float>& plane_depths) const override;
  std::string Name() const override;

 private:
  std::shared_ptr<const InferenceEngine> engine_;
  InputSpec spec_;
};

// ---- The weight-free default depth (geometric_prior.cc; docs/models.md): a ground plane by image
// row (disparity rising linearly below a horizon at 40% of the height, constant above it), refined
// along image edges by an edge-aware domain-transform filter guided by the photo, so that depth
// changes follow object boundaries. Output: relative inverse depth, mapped as --depth-kind inverse.
class GeometricDepthPrior : public DepthProvider {
 public:
  SceneDepth Estimate(const cv::Mat3b& image, const std::string& source) const override;
  std::string Name() const override { return "geometric-prior"; }
  // The relative inverse depth itself (larger = nearer), before MakeSceneDepth.
  static cv::Mat1f InverseDepth(const cv::Mat3b& image);
};

// Edge-aware smoothing of `map` guided by `guide` (8-bit BGR): Gastal and Oliveira's recursive
// domain-transform filter, 3 iterations. sigma_s in pixels, sigma_r on colours in 0..1.
cv::Mat1f DomainTransformFilter(const cv::Mat1f& map, const cv::Mat3b& guide, double sigma_s, double sigma_r);

}  // namespace fa
