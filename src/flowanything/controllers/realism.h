#pragma once
// Realism against real second views (docs/realism.md): render a real second view from the first
// frame, its true depth and the true relative pose with our generator (MPI, crack closing, fill
// mask, filler), and score it against the real frame per region, beside the forward-splat + Telea
// baseline (render/forward_splat.h). With the second frame's own depth (RGB-D sequences) the
// regions come from the true geometry, and the fill mask (hole.png) is scored on them too.
#include <array>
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
// per pixel, the mean over the channels.
cv::Mat1d SsimMap(const cv::Mat3b& a, const cv::Mat3b& b);
// SsimMap averaged over the pixels where mask != 0. NaN for an empty mask.
double MaskedSsim(const cv::Mat3b& a, const cv::Mat3b& b, const cv::Mat1b& mask);

struct RealismOptions {
  int planes = 64;          // MPI planes
  double close_gap = 4.0;   // RgbdMpiOptions::close_gap of the renderer under test
  int crack_radius = 1;     // CrackClosingOptions::radius of the renderer under test
  float hole_coverage = 0.5f;  // target pixels covered less than this are filled
  double hidden_depth_tolerance = 0.05;  // true geometry: hidden when the source surface is nearer by more than this share of the depth
  int edge_band = 1;  // true geometry: a pixel whose class changes when its first-frame position moves this many px is "edge"
  std::string save_dir;        // non-empty: write there (PNG) each method's view and fill mask, ours' fill reasons and rendered depth (mm), the regions
  void Check() const;
};

// The regions of the second view a score is split into.
//  covered: shows a surface the first frame shows (and maps it with magnification <= 2);
//  stretched: covered, but the true mapping magnifies it by more than 2 in some direction;
//  revealed: hidden in the first frame behind a nearer surface (disoccluded);
//  missing_depth: lands on a first-frame pixel without a depth value;
//  out_of_frame: outside the first frame (content entering the frame);
//  edge: true geometry only: covered, revealed or missing depth, but which one changes when the
//  first-frame position moves by 1 px (the depth and colour of a Kinect frame are registered to
//  about that): scored, but in neither the recall nor the precision of the fill mask.
enum RealismRegion { kCoveredRegion, kStretchedRegion, kRevealedRegion, kMissingDepthRegion, kOutOfFrameRegion, kEdgeRegion, kRegionCount };
const char* RealismRegionName(int region);  // "covered", "stretched", "revealed", "missing_depth", "out_of_frame", "edge"

struct RegionScore {
  long pixels = 0;
  double sse = 0;       // squared error summed over the region's pixels and channels
  double ssim_sum = 0;  // SsimMap summed over the region's pixels
  long marked = -1;     // pixels of the region in the method's fill mask; -1: the method has none
  double Psnr() const;  // peak 255; NaN for an empty region
  double Ssim() const;  // NaN for an empty region
  double MarkedFraction() const;  // marked / pixels; NaN without a mask or pixels
  void Add(const RegionScore& o);
};

struct RealismRow {
  std::string method;  // "forward-splat+telea" or "mpi+FILLER"
  std::array<RegionScore, kRegionCount> regions;
  double ms = 0;       // rendering + filling one view (the baseline: splat + Telea)
  double filled_fraction = 0;  // share of the view the method filled
  long marked_covered = -1;    // fill-mask pixels in the covered region (precision = 1 - this / marked)
  long marked = -1;            // fill-mask pixels in any region but edge
  double Precision() const;    // share of the marked pixels (edge excluded) that are not covered; NaN without a mask
};

struct RealismReport {
  std::string source;
  int width = 0, height = 0;
  int pairs = 1;       // how many scenes were pooled
  bool true_geometry = false;  // regions from the second frame's depth
  std::vector<RealismRow> rows;  // the baseline first
  nlohmann::json Json() const;
  std::string Table() const;
};
// Pooled: sums of every region's pixels and errors (PSNR from the pooled squared error, SSIM the
// mean over all pooled pixels), ms averaged. The reports must have the same methods in order.
RealismReport PoolReports(const std::vector<RealismReport>& reports, const std::string& source);

// Masks 0/1, disjoint.
struct RealismRegions {
  std::array<cv::Mat1b, kRegionCount> masks;
};

// What realism is measured on: a frame with metric depth, the camera pair, and the real second view.
struct RealismScene {
  std::string source;        // for reports and errors
  cv::Mat3b image, second;   // the first frame, the real second view (same size)
  cv::Mat1f depth;           // metric depth of `image`; <= 0 or non-finite = unknown
  cv::Mat1f second_depth;    // metric depth of `second` (may be empty): regions from true geometry
  ViewPair views;            // intrinsics of both and the motion X_2 = R X_1 + t
};
RealismScene StereoScene(const StereoPair& pair);
// An RGB-D frame (depth file value times depth_scale = metric depth; PNG 16-bit, PFM, TIFF) and a
// second real frame with its relative pose. `second_k` defaults to `k`. Errors name the file.
RealismScene RgbdScene(const std::string& image, const std::string& depth, double depth_scale, const Intrinsics& k,
                       const std::string& second, const Rigid3& motion, const Intrinsics* second_k = nullptr);

// An RGB-D sequence in the 7-Scenes layout: frame-NNNNNN.color.png, frame-NNNNNN.depth.png
// (16-bit, millimetres; 0 and 65535 unknown), frame-NNNNNN.pose.txt (4x4 camera-to-world) and
// camera-intrinsics.txt (3x3).
struct RgbdSequence {
  std::string dir;
  Intrinsics k;
  std::vector<int> frames;  // frame numbers, ascending
};
RgbdSequence ReadRgbdSequence(const std::string& dir);
// "a:b,c:d" (frame numbers) -> pairs; throws OptionError naming `field` on a bad spec.
std::vector<std::pair<int, int>> ParseFramePairs(const std::string& spec, const std::string& field);
// Every frame with the frame `gap` places later in the sequence's order.
std::vector<std::pair<int, int>> PairsWithGap(const RgbdSequence& s, int gap);
// Frame a rendered into frame b: motion inv(T_b) T_a, both depths. Errors name the file.
RealismScene SequenceScene(const RgbdSequence& s, int a, int b);

// The regions of scene's second view: from true geometry when second_depth is given (each second
// pixel with depth lifted, moved into the first camera and projected), else from a forward splat
// of the first depth (covered = its hits closed by 3x3; out of frame = the others whose content
// at the farthest depth rendered near them lies outside the first frame; revealed = the rest).
RealismRegions TrueRegions(const RealismScene& scene, const RealismOptions& options);

// fillers: inpainter names (MakeInpainter), each run through the generator (ImageScene).
RealismReport EvaluateRealism(const RealismScene& scene, const std::vector<std::string>& fillers,
                              const RealismOptions& options, RealismRegions* regions = nullptr);
RealismReport EvaluateStereoRealism(const StereoPair& pair, const std::vector<std::string>& fillers,
                                    const RealismOptions& options, RealismRegions* regions = nullptr);

}  // namespace fa
