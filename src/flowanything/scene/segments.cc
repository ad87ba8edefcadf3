#include "flowanything/scene/segments.h"

#include <algorithm>
#include <map>

#include <opencv2/imgproc.hpp>

#include "flowanything/io/image_io.h"
#include "flowanything/util/error.h"
#include "flowanything/util/rng.h"

namespace fa {

cv::Mat1i ReadInstanceMask(const std::string& path, cv::Size size) {
  cv::Mat m = DecodeImageFile(path);
  if (m.channels() == 3 || m.channels() == 4) {
    std::vector<cv::Mat> ch;
    cv::split(m, ch);
    if (cv::norm(ch[0], ch[1], cv::NORM_INF) != 0 || cv::norm(ch[0], ch[2], cv::NORM_INF) != 0)
      throw FileError(path, "instance mask has colour channels; expected one channel of instance ids");
    m = ch[0];
  }
  if (m.channels() != 1 || (m.depth() != CV_8U && m.depth() != CV_16U))
    throw FileError(path, "instance mask must be an 8- or 16-bit one-channel image");
  if (m.size() != size)
    throw FileError(path, "mask is " + std::to_string(m.cols) + "x" + std::to_string(m.rows) + " but the image is " +
                              std::to_string(size.width) + "x" + std::to_string(size.height));
  cv::Mat1i ids;
  m.convertTo(ids, CV_32S);
  double lo, hi;
  cv::minMaxLoc(ids, &lo, &hi);
  // Binary 0/255 masks are one instance.
  if (m.depth() == CV_8U && hi == 255 && cv::countNonZero((ids != 0) & (ids != 255)) == 0) ids /= 255;
  return ids;
}

cv::Mat1i ProposeObjectsFromDepth(const cv::Mat1f& disparity, double p_min, double p_max) {
  const int w = disparity.cols, h = disparity.rows;
  // The farthest disparity nearby, at quarter resolution for speed.
  cv::Mat1f small, far_small, far;
  cv::resize(disparity, small, cv::Size(std::max(1, w / 4), std::max(1, h / 4)), 0, 0, cv::INTER_AREA);
  const int k = std::max(3, (std::max(w, h) / 8) / 4 * 2 + 1);
  cv::erode(small, far_small, cv::getStructuringElement(cv::MORPH_RECT, {k, k}));
  cv::resize(far_small, far, disparity.size(), 0, 0, cv::INTER_LINEAR);
  const float min_gap = static_cast<float>(4 * (p_max - p_min) / 63);
  cv::Mat1b front(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float p = disparity(y, x), f = far(y, x);
      front(y, x) = (p > 1.25f * f && p - f > min_gap) ? 255 : 0;
    }
  cv::morphologyEx(front, front, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  cv::Mat1i cc, stats;
  cv::Mat centroids;
  const int n = cv::connectedComponentsWithStats(front, cc, stats, centroids, 8, CV_32S);
  std::vector<std::pair<int, int>> by_area;  // (area, label)
  for (int i = 1; i < n; ++i) {
    const int area = stats(i, cv::CC_STAT_AREA);
    if (area <= w * h / 2) by_area.emplace_back(area, i);
  }
  std::sort(by_area.begin(), by_area.end(), [](auto a, auto b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
  std::vector<int> relabel(n, 0);
  for (size_t i = 0; i < by_area.size(); ++i) relabel[by_area[i].second] = static_cast<int>(i) + 1;
  for (int& v : cc) v = relabel[v];
  return cc;
}

Segmentation PickObjects(const cv::Mat1i& instances, const ObjectPick& pick, uint64_t seed) {
  Segmentation s;
  s.labels = cv::Mat1b(instances.size(), uchar(0));
  if (pick.max_objects <= 0 || instances.empty()) return s;
  std::map<int, int> area;
  for (const int v : instances)
    if (v > 0) ++area[v];
  if (area.empty()) return s;
  const int min_area = static_cast<int>(pick.min_area_fraction * instances.total());
  std::vector<ObjectInfo> candidates;
  for (const auto& [id, a] : area)
    if (a >= std::max(1, min_area)) candidates.push_back({id, a});
  if (pick.order == ObjectOrder::kRandom) {
    Rng rng(seed ^ 0x6f626a6563747321ull);
    for (size_t i = candidates.size(); i > 1; --i) std::swap(candidates[i - 1], candidates[rng.NextU64() % i]);
  } else {
    std::stable_sort(candidates.begin(), candidates.end(), [](const ObjectInfo& a, const ObjectInfo& b) { return a.area > b.area; });
  }
  if (static_cast<int>(candidates.size()) > pick.max_objects) candidates.resize(pick.max_objects);
  if (candidates.size() > 254) candidates.resize(254);
  s.objects = candidates;
  std::vector<uchar> label_of(area.rbegin()->first + 1, 0);
  for (size_t k = 0; k < candidates.size(); ++k) label_of[candidates[k].instance] = static_cast<uchar>(k + 1);
  for (int y = 0; y < instances.rows; ++y)
    for (int x = 0; x < instances.cols; ++x) {
      const int v = instances(y, x);
      if (v > 0) s.labels(y, x) = label_of[v];
    }
  return s;
}

}  // namespace fa
