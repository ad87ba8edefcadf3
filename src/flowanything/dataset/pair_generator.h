#pragma once
// One image with its depth -> training pairs: MPI (once per image) -> motion -> rendering ->
// occlusion and holes -> inpainting. Pure computation; writing is sample_writer's job.
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "flowanything/depth/scene_depth.h"
#include "flowanything/geometry/intrinsics.h"
#include "flowanything/geometry/rigid3.h"
#include "flowanything/inpaint/inpainter.h"
#include "flowanything/mpi/mpi.h"
#include "flowanything/scene/motion_sampler.h"

namespace fa {

struct GeneratorOptions {
  int planes = 64;
  MotionRanges ranges = MotionRanges::Preset("driving");
  std::optional<Rigid3> motion;  // explicit motion instead of sampling
  std::string inpainter = "pullpush";
  float hole_coverage = 0.5f;  // target pixels covered less than this are holes
};

struct PairStats {
  double flow_mean = 0, flow_max = 0;  // |F| over valid pixels
  double occluded_fraction = 0;        // occ among valid source pixels
  double hole_fraction = 0;            // holes among target pixels
};

struct StageTimes {
  double mpi_ms = 0, render_ms = 0, inpaint_ms = 0;
};

struct Pair {
  cv::Mat3b img1, img2;
  cv::Mat2f flow;
  cv::Mat1b valid, occ, hole;
  cv::Mat1f depth1, depth2;  // source depth z_s, rendered target depth D_t (0 in holes)
  Rigid3 motion;
  PairStats stats;
};

// Everything that stays the same for all pairs of one image.
class ImageScene {
 public:
  // Builds the MPI with a background band wide enough for every motion `options` can produce.
  ImageScene(cv::Mat3b image, SceneDepth depth, const Intrinsics& intrinsics, const GeneratorOptions& options);

  // The pair for one motion; seeds pick motions outside (see MotionFor).
  Pair Render(const Rigid3& motion, StageTimes* times = nullptr) const;
  // The explicit motion, or one sampled from the ranges with `seed`. Translations of presets are
  // in units of the nearest scene depth (1 for relative depth), so presets give similar flow on
  // metric and relative inputs.
  Rigid3 MotionFor(uint64_t seed) const;

  const Intrinsics& intrinsics() const { return intrinsics_; }
  const SceneDepth& depth() const { return depth_; }
  const Mpi& mpi() const { return mpi_; }
  double mpi_ms() const { return mpi_ms_; }

 private:
  cv::Mat3b image_;
  SceneDepth depth_;
  Intrinsics intrinsics_;
  GeneratorOptions options_;
  std::unique_ptr<Inpainter> inpainter_;
  Mpi mpi_;
  double mpi_ms_ = 0;
};

PairStats ComputeStats(const cv::Mat2f& flow, const cv::Mat1b& valid, const cv::Mat1b& occ, const cv::Mat1b& hole);

}  // namespace fa
