#pragma once
// Segments of a scene (DESIGN.md section 5): the background and up to K moving objects, from an
// instance mask file or proposed from depth alone.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowanything/util/enum_names.h"

namespace fa {

// Instance mask file: one channel (8 or 16 bit; grey stored as RGB is accepted), 0 = background,
// k = instance k. A binary mask (values 0 and 255) is one instance. Throws fa::Error naming the
// file for a missing/unreadable file or a size other than `size`.
cv::Mat1i ReadInstanceMask(const std::string& path, cv::Size size);

// Objects from depth alone: connected regions that stand clearly in front of their surroundings
// (disparity at least 25% above the farthest disparity within 1/8 of the image size, and at least
// 4 plane steps of the 64-plane range), opened by a 5x5 square, at most half the image.
// Returns an instance image, instances numbered by decreasing area.
cv::Mat1i ProposeObjectsFromDepth(const cv::Mat1f& disparity, double p_min, double p_max);

// Which K of the eligible instances become the moving objects.
enum class ObjectOrder {
  kLargest,  // the K largest (ties: smaller id first)
  kRandom,   // K of them chosen with the pair seed
};
inline constexpr EnumName<ObjectOrder> kObjectOrderNames[] = {{ObjectOrder::kLargest, "largest"}, {ObjectOrder::kRandom, "random"}};

struct ObjectPick {
  int max_objects = 0;               // K; 0 turns objects off
  double min_area_fraction = 0.005;  // instances smaller than this share of the image are skipped
  ObjectOrder order = ObjectOrder::kLargest;
};

struct ObjectInfo {
  int instance = 0;  // the id in the instance image
  int area = 0;      // pixels
};

struct Segmentation {
  cv::Mat1b labels;                  // 0 = background, k = chosen object k (1..K)
  std::vector<ObjectInfo> objects;   // objects[k - 1]
  int count() const { return static_cast<int>(objects.size()); }
};

// The rule: drop instances below the minimum area, then take the K largest (ties: smaller id
// first) or, with ObjectOrder::kRandom, K of them chosen with `seed`; chosen objects are numbered 1..K in
// that order.
Segmentation PickObjects(const cv::Mat1i& instances, const ObjectPick& pick, uint64_t seed);

}  // namespace fa
