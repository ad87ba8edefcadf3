#include "flowanything/scene/object_proposals.h"

#include <algorithm>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "flowanything/io/image_codec.h"
#include "flowanything/scene/segments.h"
#include "flowanything/util/error.h"

namespace fa {

void ObjectProposalOptions::Check() const {
  if (wanted < 0 || wanted > 254) throw Error("object proposals: wanted must be in 0..254");
  if (!(min_area > 0 && max_area > min_area && max_area <= 1)) throw Error("object proposals: need 0 < min_area < max_area <= 1");
  if (work_size < 32) throw Error("object proposals: work_size must be >= 32");
  if (!(graph_sigma >= 0 && graph_k > 0 && depth_weight >= 0)) throw Error("object proposals: bad graph segmentation parameters");
}

cv::Mat1i ProposeObjects(const cv::Mat3b& image, const cv::Mat1f& disparity, double p_min, double p_max,
                         const ObjectProposalOptions& o) {
  o.Check();
  const int w = image.cols, h = image.rows;
  const double total = static_cast<double>(w) * h;
  cv::Mat1i strict = ProposeObjectsFromDepth(disparity, p_min, p_max);
  // Keep the strict proposals that are large enough.
  struct Region {
    cv::Mat1b mask;
    int area;
    double score;
  };
  std::vector<Region> regions;
  {
    double lo, hi;
    cv::minMaxLoc(strict, &lo, &hi);
    for (int id = 1; id <= hi; ++id) {
      const cv::Mat1b m = strict == id;
      const int a = cv::countNonZero(m);
      if (a >= o.min_area * total) regions.push_back({m, a, 1e9});
    }
  }
  cv::Mat1b taken(h, w, uchar(0));
  for (const Region& r : regions) taken |= r.mask;
  if (static_cast<int>(regions.size()) < o.wanted) {
    // Graph segmentation of colour + depth at the working size.
    const double s = std::min(1.0, static_cast<double>(o.work_size) / std::max(w, h));
    const cv::Size ws(std::max(8, static_cast<int>(w * s + 0.5)), std::max(8, static_cast<int>(h * s + 0.5)));
    cv::Mat3b small;
    cv::Mat1f small_disp;
    cv::resize(image, small, ws, 0, 0, cv::INTER_AREA);
    cv::resize(disparity, small_disp, ws, 0, 0, cv::INTER_AREA);
    cv::Mat1f depth_channel = (small_disp - p_min) * (255.0 * o.depth_weight / (p_max - p_min));
    std::vector<cv::Mat> ch;
    cv::split(small, ch);
    for (cv::Mat& c : ch) c.convertTo(c, CV_32F);
    ch.push_back(depth_channel);
    cv::Mat input;
    cv::merge(ch, input);
    const int min_size = std::max(4, static_cast<int>(o.min_area * ws.area() * 0.5));
    cv::Mat labels_any;
    std::string why, error;
    const CvCodecsPluginApi* api = CvCodecsPlugin(&why);
    if (!api) throw Error("object proposals need OpenCV's ximgproc: " + why);
    if (!api->graph_segmentation(input, o.graph_sigma, static_cast<float>(o.graph_k), min_size, &labels_any, &error))
      throw Error("graph segmentation failed (" + FirstLine(error) + ")");
    const cv::Mat1i labels_small = labels_any;
    cv::Mat1i labels;
    cv::resize(labels_small, labels, image.size(), 0, 0, cv::INTER_NEAREST);
    double lo, hi;
    cv::minMaxLoc(labels, &lo, &hi);
    const double step = (p_max - p_min) / 63;
    const int ring = std::max(3, std::max(w, h) / 40);
    const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * ring + 1, 2 * ring + 1});
    std::vector<Region> graph;
    for (int id = 0; id <= hi; ++id) {
      cv::Mat1b m = labels == id;
      // One closed piece: the largest connected component, small gaps closed.
      cv::morphologyEx(m, m, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
      cv::Mat1i cc, stats;
      cv::Mat centroids;
      const int n = cv::connectedComponentsWithStats(m, cc, stats, centroids, 8, CV_32S);
      if (n < 2) continue;
      int best = 1;
      for (int i = 2; i < n; ++i)
        if (stats(i, cv::CC_STAT_AREA) > stats(best, cv::CC_STAT_AREA)) best = i;
      m = cc == best;
      m &= ~taken;
      const int a = cv::countNonZero(m);
      if (a < o.min_area * total || a > o.max_area * total) continue;
      cv::Mat1b around;
      cv::dilate(m, around, kernel);
      around &= ~m;
      if (cv::countNonZero(around) == 0) continue;
      const double contrast = (cv::mean(disparity, m)[0] - cv::mean(disparity, around)[0]) / step;
      if (contrast < o.min_contrast) continue;
      // Nearer than the surroundings and not tiny; touching the frame on many sides counts against.
      const cv::Rect box = cv::boundingRect(m);
      const int sides = (box.x == 0) + (box.y == 0) + (box.br().x == w) + (box.br().y == h);
      graph.push_back({m, a, contrast * std::sqrt(a / total) / (1 + sides)});
    }
    std::stable_sort(graph.begin(), graph.end(), [](const Region& a, const Region& b) { return a.score > b.score; });
    for (Region& g : graph) {
      if (static_cast<int>(regions.size()) >= o.wanted) break;
      g.mask &= ~taken;  // earlier picks win overlaps
      g.area = cv::countNonZero(g.mask);
      if (g.area < o.min_area * total) continue;
      taken |= g.mask;
      regions.push_back(std::move(g));
    }
  }
  std::stable_sort(regions.begin(), regions.end(), [](const Region& a, const Region& b) { return a.area > b.area; });
  cv::Mat1i out(h, w, 0);
  for (size_t i = 0; i < regions.size(); ++i) out.setTo(static_cast<int>(i) + 1, regions[i].mask);
  return out;
}

}  // namespace fa
