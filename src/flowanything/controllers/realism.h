#pragma once
// Realism against real second views (docs/realism.md): render the right image of a rectified
// stereo pair from the left image, its true disparity and the true baseline with our pipeline,
// and score it against the real right image on three regions: covered (right pixels a left pixel
// lands on), disoccluded (not covered, inside the frame), out of frame (no depth maps them into
// the left image), beside the forward-splat + Telea baseline (render/forward_splat.h).
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "flowanything/render/renderer.h"

namespace fa {

// A rectified stereo pair in the Middlebury 2014 layout: DIR/*left*.png (or im0.png), the right
// image (*right*.png or im1.png), disp_left.pfm (or disp0.pfm; pixels, non-finite = unknown) and
// calib.txt (f, cx, cy, doffs, baseline in mm; or Middlebury's cam0=[f 0 cx; 0 f cy; 0 0 1]).
struct StereoPair {
  std::string dir;
  cv::Mat3b left, right;
  cv::Mat1f disparity;  // of the left image, pixels; non-finite or <= 0 = unknown
  double f = 0, cx = 0, cy = 0, doffs = 0, baseline_m = 0;
};
// Throws fa::Error naming the file that is missing or bad.
StereoPair ReadStereoPair(const std::string& dir);
// Metric depth of the left image: z = baseline * f / (d + doffs); unknown disparity gives 0.
cv::Mat1f StereoDepth(const StereoPair& s);
// Left camera to right camera: X_r = X_l - (baseline, 0, 0); the right principal point is cx + doffs.
ViewPair StereoViews(const StereoPair& s);

// SSIM (Wang et al. 2004: 11x11 Gaussian, sigma 1.5, K1 0.01, K2 0.03, peak 255) of a against b,
// per channel, averaged over the pixels where mask != 0 and over channels. NaN for an empty mask.
double MaskedSsim(const cv::Mat3b& a, const cv::Mat3b& b, const cv::Mat1b& mask);

struct RealismOptions {
  int planes = 64;          // MPI planes
  double close_gap = 4.0;   // RgbdMpiOptions::close_gap of the renderer under test
  int crack_radius = 1;     // CrackClosingOptions::radius of the renderer under test
  float hole_coverage = 0.5f;  // target pixels covered less than this are filled
  std::string save_dir;        // non-empty: write each method's view and the region masks there (PNG)
  void Check() const;
};

struct RegionScore {
  long pixels = 0;
  double psnr = 0, ssim = 0;  // NaN for an empty region
};

struct RealismRow {
  std::string method;  // "forward-splat+telea" or "mpi+FILLER"
  RegionScore covered, disoccluded, out_of_frame;
  double ms = 0;       // rendering + filling one view (the baseline: splat + Telea)
  double filled_fraction = 0;  // share of the view the method filled
};

struct RealismReport {
  std::string source;
  int width = 0, height = 0;
  std::vector<RealismRow> rows;  // the baseline first
  nlohmann::json Json() const;
  std::string Table() const;
};

// Regions of the right view: seen = right pixels some left pixel lands on (forward splat of the
// depth with unknown values filled as MakeSceneDepth does, closed by 3x3), out_of_frame = not seen and outside the left frame for every
// plane depth, disoccluded = the rest. Masks 0/1.
struct RealismRegions {
  cv::Mat1b covered, disoccluded, out_of_frame;
};

// What realism is measured on: a frame with metric depth, the camera pair, and the real second view.
struct RealismScene {
  std::string source;        // for reports and errors
  cv::Mat3b image, second;   // the first frame, the real second view (same size)
  cv::Mat1f depth;           // metric depth of `image`; <= 0 or non-finite = unknown
  ViewPair views;            // intrinsics of both and the motion X_2 = R X_1 + t
};
RealismScene StereoScene(const StereoPair& pair);
// An RGB-D frame (depth file value times depth_scale = metric depth; PNG 16-bit, PFM, TIFF) and a
// second real frame with its relative pose. `second_k` defaults to `k`. Errors name the file.
RealismScene RgbdScene(const std::string& image, const std::string& depth, double depth_scale, const Intrinsics& k,
                       const std::string& second, const Rigid3& motion, const Intrinsics* second_k = nullptr);

// fillers: inpainter names (MakeInpainter), plus "mpi" = the MPI's own background completion
// (DESIGN.md section 3) with pull-push for what it leaves.
RealismReport EvaluateRealism(const RealismScene& scene, const std::vector<std::string>& fillers,
                              const RealismOptions& options, RealismRegions* regions = nullptr);
RealismReport EvaluateStereoRealism(const StereoPair& pair, const std::vector<std::string>& fillers,
                                    const RealismOptions& options, RealismRegions* regions = nullptr);

}  // namespace fa
