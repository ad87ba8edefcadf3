#include "flowanything/scene/object_depth.h"

#include <algorithm>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "flowanything/util/error.h"

namespace fa {

namespace {

// A pixel of object k within e of its border (e = an eighth of its bounding box's smaller side; the
// image frame is no border) is no farther than its nearest interior pixel of known depth (the
// object eroded by e), if that is within 2e of it: a part of the object too thin to have an
// interior of its own (a stem, a leg) keeps its depth. Distance transforms: the cost does not grow
// with e. With hold_unknown, a pixel of unknown depth (rendered at its farthest neighbour's) takes
// its nearest interior pixel's depth, however far that is.
void HoldBorderToInterior(cv::Mat1f& out, const cv::Mat1b& labels, const cv::Mat1b& known, int k, const cv::Rect& box,
                          bool hold_unknown) {
  const int e = std::min(box.width, box.height) / 8;
  if (e < 1) return;
  const cv::Rect roi = cv::Rect(box.x - 1, box.y - 1, box.width + 2, box.height + 2) & cv::Rect(0, 0, labels.cols, labels.rows);
  const cv::Mat1b member = labels(roi) == k;
  cv::Mat1b padded;  // beyond the image frame counts as the object's
  cv::copyMakeBorder(member, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, 255);
  cv::Mat1f to_outside;
  cv::distanceTransform(padded, to_outside, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::Mat1b interior = to_outside(cv::Rect(1, 1, roi.width, roi.height)) > e;
  if (!known.empty()) interior &= known(roi) != 0;
  if (cv::countNonZero(interior) == 0) return;
  // Each pixel's nearest interior pixel (labelled: each zero pixel of the input gets its own label).
  cv::Mat1f to_interior;
  cv::Mat1i nearest;
  cv::distanceTransform(~interior, to_interior, nearest, cv::DIST_L2, cv::DIST_MASK_5, cv::DIST_LABEL_PIXEL);
  cv::Mat1f o = out(roi);
  std::vector<float> disparity_of(static_cast<size_t>(cv::countNonZero(interior)) + 1, 0.f);
  for (int y = 0; y < roi.height; ++y)
    for (int x = 0; x < roi.width; ++x)
      if (interior(y, x)) disparity_of[std::min<size_t>(nearest(y, x), disparity_of.size() - 1)] = o(y, x);
  for (int y = 0; y < roi.height; ++y)
    for (int x = 0; x < roi.width; ++x) {
      if (!member(y, x) || interior(y, x)) continue;
      const float held = disparity_of[std::min<size_t>(nearest(y, x), disparity_of.size() - 1)];
      if (known.empty() || known(roi.y + y, roi.x + x)) {
        if (to_interior(y, x) <= 2 * e) o(y, x) = std::max(o(y, x), held);
      } else if (hold_unknown) {
        o(y, x) = held;
      }
    }
}

}  // namespace

cv::Mat1f BoundObjectDepths(const cv::Mat1f& disparity, const cv::Mat1b& labels, const cv::Mat1b& known,
                            const Intrinsics& intrinsics, bool hold_unknown) {
  if (labels.size() != disparity.size() || (!known.empty() && known.size() != disparity.size()))
    throw Error("object depths: labels, known and disparity sizes differ");
  double max_label = 0;
  if (!labels.empty()) cv::minMaxLoc(labels, nullptr, &max_label);
  const int count = static_cast<int>(max_label);
  cv::Mat1f out = disparity.clone();
  if (count <= 0) return out;
  // Per object: its known disparities and its bounding box.
  std::vector<std::vector<float>> values(count + 1);
  std::vector<cv::Rect> box(count + 1);
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x) {
      const int k = labels(y, x);
      if (k <= 0 || (!known.empty() && !known(y, x))) continue;
      values[k].push_back(disparity(y, x));
      box[k] = box[k].area() == 0 ? cv::Rect(x, y, 1, 1) : box[k] | cv::Rect(x, y, 1, 1);
    }
  std::vector<float> lo(count + 1, 0), hi(count + 1, 0);
  for (int k = 1; k <= count; ++k) {
    std::vector<float>& v = values[k];
    if (v.empty()) continue;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    const double z = 1.0 / v[v.size() / 2];
    const double half = 0.5 * z * std::max(box[k].width / intrinsics.fx, box[k].height / intrinsics.fy);
    lo[k] = static_cast<float>(1.0 / (z + half));
    hi[k] = static_cast<float>(1.0 / std::max(z - half, 0.5 * z));  // never nearer than half its depth
  }
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x) {
      const int k = labels(y, x);
      if (k <= 0 || hi[k] == 0 || (!known.empty() && !known(y, x) && !hold_unknown)) continue;
      out(y, x) = std::clamp(out(y, x), lo[k], hi[k]);
    }
  for (int k = 1; k <= count; ++k)
    if (hi[k] > 0) HoldBorderToInterior(out, labels, known, k, box[k], hold_unknown);
  return out;
}

}  // namespace fa
