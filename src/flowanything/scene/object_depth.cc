#include "flowanything/scene/object_depth.h"

#include <algorithm>
#include <limits>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "flowanything/util/error.h"

namespace fa {

cv::Mat1f BoundObjectDepths(const cv::Mat1f& disparity, const cv::Mat1b& labels, const cv::Mat1b& known,
                            const Intrinsics& intrinsics) {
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
      if (k <= 0 || hi[k] == 0 || (!known.empty() && !known(y, x))) continue;
      out(y, x) = std::clamp(out(y, x), lo[k], hi[k]);
    }
  // And no farther than its interior: a pixel within e of the object's border (e = an eighth of its
  // bounding box's smaller side) is no farther than its nearest interior pixel (the object eroded
  // by e). Distance transforms throughout: the cost does not grow with e.
  for (int k = 1; k <= count; ++k) {
    const int e = std::min(box[k].width, box[k].height) / 8;
    if (hi[k] == 0 || e < 1) continue;
    const cv::Rect all(0, 0, labels.cols, labels.rows);
    const cv::Rect roi = cv::Rect(box[k].x - 1, box[k].y - 1, box[k].width + 2, box[k].height + 2) & all;
    cv::Mat1b member = labels(roi) == k;
    if (!known.empty()) member &= known(roi) != 0;
    cv::Mat1b padded;  // 0 outside the image too
    cv::copyMakeBorder(member, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, 0);
    cv::Mat1f to_outside;
    cv::distanceTransform(padded, to_outside, cv::DIST_L2, cv::DIST_MASK_3);
    const cv::Mat1b interior = to_outside(cv::Rect(1, 1, roi.width, roi.height)) > e;
    if (cv::countNonZero(interior) == 0) continue;
    // The nearest interior pixel of each pixel: OpenCV numbers the zero pixels in raster order.
    cv::Mat1f unused;
    cv::Mat1i nearest;
    cv::distanceTransform(~interior, unused, nearest, cv::DIST_L2, cv::DIST_MASK_3, cv::DIST_LABEL_PIXEL);
    std::vector<float> interior_disparity(1, 0.f);
    cv::Mat1f o = out(roi);
    for (int y = 0; y < roi.height; ++y)
      for (int x = 0; x < roi.width; ++x)
        if (interior(y, x)) interior_disparity.push_back(o(y, x));
    for (int y = 0; y < roi.height; ++y)
      for (int x = 0; x < roi.width; ++x)
        if (member(y, x) && !interior(y, x)) o(y, x) = std::max(o(y, x), interior_disparity[nearest(y, x)]);
  }
  return out;
}

}  // namespace fa
