#pragma once
// From a depth file (or a model's output) to the disparity p = 1/z that the MPI is built on,
// DESIGN.md section 2.
#include <string>

#include <opencv2/core.hpp>

#include "flowanything/util/enum_names.h"

namespace fa {

enum class DepthKind {
  kDepth,      // metric depth z (file value * scale)
  kDisparity,  // metric disparity p = 1/z (file value * scale)
  kInverse,    // relative inverse depth as monocular networks output: larger = nearer, affine-free
};
inline constexpr EnumName<DepthKind> kDepthKindNames[] = {
    {DepthKind::kDepth, "depth"}, {DepthKind::kDisparity, "disparity"}, {DepthKind::kInverse, "inverse"}};
DepthKind ParseDepthKind(const std::string& name);  // "depth" | "disparity" | "inverse"; OptionError("depth_kind")
const char* DepthKindName(DepthKind kind);

// What the MPI needs: a complete disparity map and the disparity range its planes span.
struct SceneDepth {
  cv::Mat1f disparity;  // p = 1/z, finite and > 0 everywhere
  double p_min = 0, p_max = 0;
  bool metric = false;  // true for kDepth / kDisparity: units are the file's
  double invalid_fraction = 0;  // share of pixels that were filled
  cv::Mat1b known;  // nonzero where the input had a depth value; empty when every pixel had one (always for kInverse)
  double NearestDepth() const { return 1.0 / p_max; }
};

// DESIGN.md's range for relative inverse depth: nearest point at z = 1, farthest at z = 1000.
inline constexpr double kRelativePMax = 1.0;
inline constexpr double kRelativePMin = 0.001;

// Reads a depth file: 16-bit or 8-bit PNG (any 1-channel image OpenCV reads, or 3/4 channels if
// grey), PFM, float TIFF or EXR. Returns raw values as float; non-finite values are kept. For
// depth and disparity (not relative inverse depth, which is often normalised to the full range),
// 65535 in a 16-bit file is the sensors' "no reading" code (Kinect, RealSense): it becomes NaN.
cv::Mat1f ReadDepthFile(const std::string& path, DepthKind kind = DepthKind::kDepth);

// Marks invalid values (0, negative, NaN, inf), fills them (rule below) and maps to disparity.
// Fill rule: invalid pixels are filled in rings from their valid 8-neighbours, each taking the
// smallest disparity (the farthest surface) among them, since missing depth is mostly occluded
// background next to a depth edge. An all-invalid map throws fa::Error naming `source`.
SceneDepth MakeSceneDepth(const cv::Mat1f& raw, DepthKind kind, double scale, const std::string& source);

// Edge-aware completion guided by colour: every pixel without a depth value (depth.known == 0)
// within `radius` px (Chebyshev) of pixels with one takes the disparity of the one among those
// whose colour is nearest its own (L1 over BGR; ties: the farthest, then scan order), and becomes
// known. Pixels farther from any value stay unknown. Unchanged when depth.known is empty.
SceneDepth CompleteDepthByColour(const cv::Mat3b& image, const SceneDepth& depth, int radius);

// The fill on its own: invalid = !(valid mask). Exposed for tests.
void FillFromFarthestNeighbour(cv::Mat1f& disparity, cv::Mat1b& valid);

}  // namespace fa
