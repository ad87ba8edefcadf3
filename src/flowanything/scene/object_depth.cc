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
  // bounding box's smaller side) is no farther than the farthest interior pixel within 2e of it.
  for (int k = 1; k <= count; ++k) {
    const int e = std::min(box[k].width, box[k].height) / 8;
    if (hi[k] == 0 || e < 1) continue;
    const cv::Mat1b member = labels(box[k]) == k;
    cv::Mat1b interior = member.clone();
    if (!known.empty()) interior &= known(box[k]) != 0;
    cv::erode(interior, interior, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * e + 1, 2 * e + 1}), {-1, -1}, 1,
              cv::BORDER_CONSTANT, 0);
    cv::Mat1f far(box[k].size(), std::numeric_limits<float>::max());
    out(box[k]).copyTo(far, interior);
    cv::erode(far, far, cv::getStructuringElement(cv::MORPH_RECT, {4 * e + 1, 4 * e + 1}), {-1, -1}, 1,
              cv::BORDER_CONSTANT, std::numeric_limits<float>::max());
    cv::Mat1f o = out(box[k]);
    for (int y = 0; y < o.rows; ++y)
      for (int x = 0; x < o.cols; ++x)
        if (member(y, x) && !interior(y, x) && (known.empty() || known(box[k].y + y, box[k].x + x)) &&
            far(y, x) < std::numeric_limits<float>::max())
          o(y, x) = std::max(o(y, x), std::min(far(y, x), hi[k]));
  }
  return out;
}

}  // namespace fa
