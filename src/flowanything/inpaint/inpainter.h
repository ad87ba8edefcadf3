#pragma once
// Filling target pixels that nothing covers. One interface for every method; an inpainter changes
// hole pixels only.
#include <memory>
#include <string>

#include <opencv2/core.hpp>

namespace fa {

// What a filler is told about the pixels to fill (every img2 pixel whose colour did not come from a
// pixel visible in img1: disocclusions behind depth edges, regions that entered the frame, holes).
struct FillInput {
  const cv::Mat3b& image;  // 8-bit BGR; fill pixels hold anything
  const cv::Mat1b& fill;   // nonzero: to fill
  const cv::Mat1f& depth;  // rendered target depth, 0 in fill pixels
  const cv::Mat1b& outside;  // nonzero: a fill pixel no scene depth maps into the source frame; may be empty
  const cv::Mat1b* not_sources = nullptr;  // nonzero: rendered pixels no fill may copy from (moving objects); may be null
  bool moving_objects = false;  // the picture has moving objects (whether or not any is in view)
};

class Inpainter {
 public:
  virtual ~Inpainter() = default;
  // image: 8-bit BGR; hole: 1 where to fill; target_depth: the rendered depth (0 in holes).
  virtual cv::Mat3b Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f& target_depth) const = 0;
  // The same, told which fill pixels lie outside the source frame; by default that is ignored.
  virtual cv::Mat3b FillRegions(const FillInput& in) const { return Fill(in.image, in.fill, in.depth); }
  virtual std::string Name() const = 0;
};

// The default filler's name ("smooth", inpaint/smooth_fill.cc).
inline constexpr const char* kDefaultInpainter = "smooth";
// The names MakeInpainter accepts, for help texts and errors.
std::string InpainterNames();

// "smooth" (the default) | "layered" | "pullpush" (fast box pyramid fill) | "telea" | "ns" (OpenCV's Telea and Navier-Stokes) |
// "depth" (pull-push from the far side of each hole's border only).
std::unique_ptr<Inpainter> MakeInpainter(const std::string& name);
std::unique_ptr<Inpainter> MakeDepthAwareInpainter();
// The default filler (inpaint/smooth_fill.cc): nearest source colour, Gaussian-smoothed over the
// fill, cross-faded into a wider blur far from the sources.
struct SmoothFillOptions {
  int side_radius = 0;       // > 0: no sources on the near side of a depth step within this many px of a disocclusion
  double sigma = 2.0;        // Gaussian over the fill pixels, px (at half resolution)
  double far_sigma = 12.0;   // the wider Gaussian far from the sources, px (at a quarter resolution)
  double blend_begin = 8.0;  // fill pixels farther than this from a source (px) fade into the wider blur,
  double blend_end = 32.0;   // reached at this distance (0: none)
  // With moving objects in the picture (FillInput::moving_objects), a source needs at least this
  // many sources among its 8 neighbours (pixels beyond the image are none; 0: any rendered pixel
  // not a moving object's is a source). A lone rendered pixel
  // beside what an object vacated is most often the object's own, missed by its mask, and would
  // give its colour to the large part of the fill nearest to it; without objects lone pixels are
  // real content (docs/method.md).
  int min_source_neighbours = 3;
};
cv::Mat3b SmoothFill(const FillInput& in, const SmoothFillOptions& options);
std::unique_ptr<Inpainter> MakeSmoothInpainter(const SmoothFillOptions& options = {});
// OpenCV contrib's xphoto::inpaint "fsr-fast" (frequency-selective reconstruction); slow, kept
// for comparison (docs/realism.md).
std::unique_ptr<Inpainter> MakeXphotoInpainter(const std::string& name);

// OpenCV's cv::inpaint (method cv::INPAINT_TELEA or cv::INPAINT_NS, radius in px) with a 2-pixel
// replicated margin marked as hole, so that holes at the image corners are filled too. Only hole
// pixels change.
cv::Mat3b OpenCvFill(const cv::Mat3b& image, const cv::Mat1b& hole, int method, double radius = 3.0);

// Pull-push (Gortler et al. 1996): every pixel where known == 0 gets a smooth fill from the
// known pixels, coarse to fine. Known pixels come back unchanged.
cv::Mat3b PullPushFill(const cv::Mat3b& image, const cv::Mat1b& known);

// The pixels a depth-aware fill may take colour from: everything outside the holes except, for a
// hole whose border spans a depth step (far/near > 1.1), the pixels nearer than the midpoint of the
// border's depth range within one hole size of the hole. target_depth: 0 = unknown.
cv::Mat1b FarSideSources(const cv::Mat1b& hole, const cv::Mat1f& target_depth);

}  // namespace fa
