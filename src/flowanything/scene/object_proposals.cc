#include "flowanything/scene/object_proposals.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "flowanything/scene/graph_segmentation.h"
#include "flowanything/scene/segments.h"
#include "flowanything/util/error.h"

namespace fa {

void ObjectProposalOptions::Check() const {
  if (wanted < 0 || wanted > 254) throw Error("object proposals: wanted must be in 0..254");
  if (!(min_area > 0 && max_area > min_area && max_area <= 1)) throw Error("object proposals: need 0 < min_area < max_area <= 1");
  if (work_size < 32) throw Error("object proposals: work_size must be >= 32");
  if (!(graph_sigma >= 0 && graph_k > 0 && depth_weight >= 0)) throw Error("object proposals: bad graph segmentation parameters");
  if (!(edge_step > 0 && max_edge_share >= 0 && max_edge_share <= 1)) throw Error("object proposals: bad depth edge parameters");
  if (border_grow < 0 || border_grow > 8) throw Error("object proposals: border_grow must be in 0..8 px");
  if (!(max_run_on_edge_share <= 1)) throw Error("object proposals: max_run_on_edge_share must be at most 1 (negative: off)");
}

namespace {

struct Dsu {
  std::vector<int> parent;
  explicit Dsu(int n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int Find(int a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  }
};

// Walks every pair of 4-neighbours (p, q) of `labels` with different labels and calls
// f(label_p, label_q, jump), jump = |disparity 1 px before p - disparity 1 px after q| along the
// pair's direction: a span of 3 px, so that a depth edge blurred over a few pixels still counts.
template <typename F>
void ForEachBorderPair(const cv::Mat1i& labels, const cv::Mat1f& disp, F&& f) {
  const int w = labels.cols, h = labels.rows;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int a = labels(y, x);
      if (x + 1 < w && labels(y, x + 1) != a)
        f(a, labels(y, x + 1), std::abs(disp(y, std::max(0, x - 1)) - disp(y, std::min(w - 1, x + 2))));
      if (y + 1 < h && labels(y + 1, x) != a)
        f(a, labels(y + 1, x), std::abs(disp(std::max(0, y - 1), x) - disp(std::min(h - 1, y + 2), x)));
    }
}

// A candidate meets a region (an object taken, or one it may be a piece of) along a good part of
// its border when their border pairs are at least this share of its perimeter, and 3 pairs.
constexpr double kMeetShare = 0.1;
bool MeetsAlongAGoodPart(int pairs, int perimeter) { return pairs >= std::max(3.0, kMeetShare * perimeter); }

// How the border of `m` (working size; pairs of 4-neighbours across it, the frame not counted)
// meets the regions of `outside` (labels 0..regions-1): per region its pairs and how many of them are
// a depth edge (disparity 3 px apart differing by more than `edge`).
struct BorderMeeting {
  int perimeter = 0;
  std::vector<int> pairs, edges;
};
BorderMeeting MeetingOf(const cv::Mat1b& m, const cv::Mat1i& outside, int regions, const cv::Mat1f& disp, float edge) {
  cv::Mat1i probe = outside.clone();
  probe.setTo(-1, m);
  BorderMeeting b{0, std::vector<int>(regions, 0), std::vector<int>(regions, 0)};
  ForEachBorderPair(probe, disp, [&](int p, int q, float jump) {
    if (p != -1 && q != -1) return;
    const int r = p == -1 ? q : p;
    ++b.perimeter;
    ++b.pairs[r];
    b.edges[r] += jump > edge;
  });
  return b;
}

// Whether `m` is a piece of a larger region of continuous depth: whether it meets one region of
// `labels` outside it along a good part of its border across which at most `max_edge_share` of the
// pairs are a depth edge. Regions that continuous were cut apart only by the merges' area cap, or a
// strict proposal ends inside a depth ramp.
bool RunsOn(const cv::Mat1b& m, const cv::Mat1i& labels, int regions, const cv::Mat1f& disp, float edge,
            double max_edge_share) {
  const BorderMeeting b = MeetingOf(m, labels, regions, disp, edge);
  for (int r = 0; r < regions; ++r)
    if (MeetsAlongAGoodPart(b.pairs[r], b.perimeter) && b.edges[r] <= max_edge_share * b.pairs[r]) return true;
  return false;
}

struct Candidate {
  cv::Mat1b mask;     // working size
  cv::Mat1b strict;   // full size, the strict proposal it grew from (empty for graph regions)
  double score = 0;
};

// The border of `m` (full size) snapped to the depth edge: each pixel within `r` of the border goes
// to the side (inside / outside, means over a window of 4r+1 px) whose disparity is clearly its
// own, or, where both sides have about the same disparity or the pixel's lies in the middle third
// between them, whose colour is closer. Then opened and closed by 3x3 and reduced to its largest
// piece.
cv::Mat1b SnapBorder(const cv::Mat1b& m, const cv::Mat3b& image, const cv::Mat1f& disp, int r, float edge) {
  const cv::Rect all(0, 0, m.cols, m.rows);
  const cv::Rect box = cv::boundingRect(m);
  if (box.area() == 0) return m.clone();
  const int pad = 3 * r + 2;
  const cv::Rect roi = cv::Rect(box.x - pad, box.y - pad, box.width + 2 * pad, box.height + 2 * pad) & all;
  const cv::Mat1b mr = m(roi);
  // More than r px inside it, and more than r px outside (distance transforms: the cost does not
  // grow with r).
  cv::Mat1f to_outside, to_inside;
  cv::distanceTransform(mr, to_outside, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::distanceTransform(~mr, to_inside, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  const cv::Mat1b inner = to_outside > r, outer = to_inside > r;
  std::vector<cv::Mat1f> in_sum(5), out_sum(5);
  std::vector<cv::Mat1f> values(5);
  disp(roi).copyTo(values[0]);
  {
    std::vector<cv::Mat> ch;
    cv::split(image(roi), ch);
    for (int c = 0; c < 3; ++c) ch[c].convertTo(values[c + 1], CV_32F);
  }
  cv::Mat1f inner_f, outer_f;
  inner.convertTo(inner_f, CV_32F, 1.0 / 255);
  outer.convertTo(outer_f, CV_32F, 1.0 / 255);
  values[4] = cv::Mat1f(roi.size(), 1.f);
  const cv::Size win(4 * r + 1, 4 * r + 1);
  for (int c = 0; c < 5; ++c) {
    cv::boxFilter(values[c].mul(inner_f), in_sum[c], CV_32F, win, {-1, -1}, false, cv::BORDER_CONSTANT);
    cv::boxFilter(values[c].mul(outer_f), out_sum[c], CV_32F, win, {-1, -1}, false, cv::BORDER_CONSTANT);
  }
  cv::Mat1b out = inner.clone();
  for (int y = 0; y < roi.height; ++y)
    for (int x = 0; x < roi.width; ++x) {
      if (inner(y, x) || outer(y, x)) continue;
      const float ni = in_sum[4](y, x), no = out_sum[4](y, x);
      bool object;
      if (ni < 0.5f || no < 0.5f) {
        object = mr(y, x) != 0;
      } else {
        const float di = in_sum[0](y, x) / ni, d_o = out_sum[0](y, x) / no, d = values[0](y, x);
        // Where the sides differ in depth, a pixel whose depth is clearly one side's goes there;
        // one in the middle third between them is on the depth map's blurred ramp, and its colour
        // decides.
        const float t = edge > 0 && std::abs(di - d_o) >= edge ? (d - d_o) / (di - d_o) : 0.5f;
        if (t > 2.f / 3 || t < 1.f / 3) {
          object = t > 0.5f;
        } else {
          float ci = 0, co = 0;
          for (int c = 1; c < 4; ++c) {
            const float v = values[c](y, x);
            ci += (v - in_sum[c](y, x) / ni) * (v - in_sum[c](y, x) / ni);
            co += (v - out_sum[c](y, x) / no) * (v - out_sum[c](y, x) / no);
          }
          object = ci < co;
        }
      }
      if (object) out(y, x) = 255;
    }
  const cv::Mat k3 = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
  cv::morphologyEx(out, out, cv::MORPH_OPEN, k3);
  cv::morphologyEx(out, out, cv::MORPH_CLOSE, k3);
  cv::Mat1i cc, stats;
  cv::Mat centroids;
  const int n = cv::connectedComponentsWithStats(out, cc, stats, centroids, 8, CV_32S);
  cv::Mat1b full(m.size(), uchar(0));
  if (n < 2) return full;
  int best = 1;
  for (int i = 2; i < n; ++i)
    if (stats(i, cv::CC_STAT_AREA) > stats(best, cv::CC_STAT_AREA)) best = i;
  full(roi).setTo(255, cc == best);
  return full;
}

}  // namespace

cv::Mat1i ProposeObjects(const cv::Mat3b& image, const cv::Mat1f& disparity, double p_min, double p_max,
                         const ObjectProposalOptions& o) {
  o.Check();
  const int w = image.cols, h = image.rows;
  const double total = static_cast<double>(w) * h;
  const double step = (p_max - p_min) / 63;
  const float edge = static_cast<float>(o.edge_step * step);
  std::vector<cv::Mat1b> strict;  // the strict proposals that are large enough
  {
    const cv::Mat1i ids = ProposeObjectsFromDepth(disparity, p_min, p_max);
    double lo, hi;
    cv::minMaxLoc(ids, &lo, &hi);
    for (int id = 1; id <= hi; ++id) {
      cv::Mat1b m = ids == id;
      if (cv::countNonZero(m) >= o.min_area * total) strict.push_back(m);
    }
  }
  cv::Mat1i out(h, w, 0);
  if (o.wanted == 0 && strict.empty()) return out;

  // Graph segmentation of colour + depth at the working size.
  const double s = std::min(1.0, static_cast<double>(o.work_size) / std::max(w, h));
  const cv::Size ws(std::max(8, static_cast<int>(w * s + 0.5)), std::max(8, static_cast<int>(h * s + 0.5)));
  const double work_total = static_cast<double>(ws.area());
  cv::Mat3b small;
  cv::Mat1f small_disp;
  cv::resize(image, small, ws, 0, 0, cv::INTER_AREA);
  cv::resize(disparity, small_disp, ws, 0, 0, cv::INTER_AREA);
  cv::Mat1i labels;
  int n = 0;
  {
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
    const GraphSegmentationPluginApi* api = GraphSegmentationPlugin(&why);
    if (!api) throw Error("object proposals need OpenCV's ximgproc: " + why);
    if (!api->graph_segmentation(input, o.graph_sigma, static_cast<float>(o.graph_k), min_size, &labels_any, &error))
      throw Error("graph segmentation failed (" + FirstLine(error) + ")");
    labels = labels_any;
    double lo, hi;
    cv::minMaxLoc(labels, &lo, &hi);
    n = static_cast<int>(hi) + 1;
  }

  // Merge adjacent regions across borders without a depth edge, most continuous borders first, as
  // long as the merged region stays within max_area (the background stays in pieces).
  {
    struct Border {
      int64_t key;
      int pairs = 0, edges = 0;
      double jump = 0;
    };
    std::vector<std::pair<int64_t, float>> pairs;
    ForEachBorderPair(labels, small_disp, [&](int a, int b, float jump) {
      pairs.emplace_back(static_cast<int64_t>(std::min(a, b)) * n + std::max(a, b), jump);
    });
    std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<Border> borders;
    for (const auto& [key, jump] : pairs) {
      if (borders.empty() || borders.back().key != key) borders.push_back({key});
      Border& b = borders.back();
      ++b.pairs;
      b.edges += jump > edge;
      b.jump += jump;
    }
    std::stable_sort(borders.begin(), borders.end(), [](const Border& a, const Border& b) {
      const double ea = static_cast<double>(a.edges) / a.pairs, eb = static_cast<double>(b.edges) / b.pairs;
      return ea != eb ? ea < eb : a.jump / a.pairs < b.jump / b.pairs;
    });
    std::vector<int> area(n, 0);
    for (const int v : labels) ++area[v];
    Dsu dsu(n);
    for (const Border& b : borders) {
      if (b.pairs < 3 || b.edges > o.max_edge_share * b.pairs) continue;
      const int ra = dsu.Find(static_cast<int>(b.key / n)), rb = dsu.Find(static_cast<int>(b.key % n));
      if (ra == rb || area[ra] + area[rb] > o.max_area * work_total) continue;
      dsu.parent[rb] = ra;
      area[ra] += area[rb];
    }
    std::vector<int> compact(n, -1);
    int m = 0;
    for (int& v : labels) {
      const int root = dsu.Find(v);
      if (compact[root] < 0) compact[root] = m++;
      v = compact[root];
    }
    n = m;
  }
  std::vector<cv::Mat1b> region(n);
  for (int i = 0; i < n; ++i) region[i] = labels == i;
  std::vector<int> region_area(n);
  for (int i = 0; i < n; ++i) region_area[i] = cv::countNonZero(region[i]);

  std::vector<Candidate> candidates;
  // The strict proposals grow to the regions they cover for the most part, or that hold most of them
  // and stand in front of their ring (a strict proposal can be just the front part of an object).
  const int ring = std::max(2, std::max(ws.width, ws.height) / 40);
  const cv::Mat ring_kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * ring + 1, 2 * ring + 1});
  const auto contrast_of = [&](const cv::Mat1b& m) {
    const cv::Rect box = cv::boundingRect(m);
    const cv::Rect roi = cv::Rect(box.x - ring, box.y - ring, box.width + 2 * ring, box.height + 2 * ring) &
                         cv::Rect(0, 0, ws.width, ws.height);
    // The ring around its outline: what it encloses (a nearer centre) is not its surroundings.
    cv::Mat1b filled(roi.size(), uchar(0)), around;
    std::vector<std::vector<cv::Point>> outline;
    cv::findContours(m(roi).clone(), outline, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    cv::drawContours(filled, outline, -1, 255, cv::FILLED);
    cv::dilate(filled, around, ring_kernel);
    around &= ~filled;
    if (cv::countNonZero(around) == 0) return -1e9;
    return (cv::mean(small_disp(roi), m(roi))[0] - cv::mean(small_disp(roi), around)[0]) / step;
  };
  std::vector<double> contrast(n, 0);
  for (int i = 0; i < n; ++i) contrast[i] = contrast_of(region[i]);
  for (const cv::Mat1b& st : strict) {
    cv::Mat1f f, f_small;
    st.convertTo(f, CV_32F, 1.0 / 255);
    cv::resize(f, f_small, ws, 0, 0, cv::INTER_AREA);
    const cv::Mat1b st_small = f_small > 0.5f;
    const int st_area = std::max(1, cv::countNonZero(st_small));
    cv::Mat1b grown = st_small.clone();
    for (int i = 0; i < n; ++i) {
      const int overlap = cv::countNonZero(region[i] & st_small);
      if (overlap == 0) continue;
      const bool covered = overlap >= 0.5 * region_area[i];
      const bool holds = overlap >= 0.5 * st_area && region_area[i] <= o.max_area * work_total && contrast[i] >= o.min_contrast;
      if (covered || holds) grown |= region[i];
    }
    if (cv::countNonZero(grown) > std::max(o.max_area * work_total, 1.0 * st_area)) grown = st_small;
    candidates.push_back({grown, st, 1e9});
  }
  // Then the regions nearer than their surroundings, by that contrast times the square root of the
  // area; touching the frame on many sides counts against.
  std::vector<Candidate> graph;
  for (int i = 0; i < n; ++i) {
    const int a = region_area[i];
    if (a < o.min_area * work_total || a > o.max_area * work_total || contrast[i] < o.min_contrast) continue;
    const cv::Rect box = cv::boundingRect(region[i]);
    const int sides = (box.x == 0) + (box.y == 0) + (box.br().x == ws.width) + (box.br().y == ws.height);
    graph.push_back({region[i], {}, contrast[i] * std::sqrt(a / work_total) / (1 + sides)});
  }
  std::stable_sort(graph.begin(), graph.end(), [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  for (Candidate& g : graph) candidates.push_back(std::move(g));

  // Take them in order. A candidate whose depth runs on into a region outside it is a piece of
  // something larger. A candidate mostly inside objects already taken, or continuous in depth with
  // one along a good part of its border, is part of that object, not another one.
  cv::Mat1i taken_small(ws, 0);  // object id + 1 at the working size
  cv::Mat1b taken(h, w, uchar(0));
  std::vector<cv::Mat1b> objects;
  // The working size's borders lie where the graph cut the depth map's blurred ramp, up to about
  // 3 working px from the silhouette: the snap reaches that far.
  const int snap_radius = std::max(2, static_cast<int>(std::ceil(3 / s)));
  for (const Candidate& c : candidates) {
    const bool is_strict = !c.strict.empty();
    if (!is_strict && static_cast<int>(objects.size()) >= o.wanted) break;
    const int a = cv::countNonZero(c.mask);
    const cv::Mat1b left = c.mask & (taken_small == 0);
    const int left_area = cv::countNonZero(left);
    if (left_area < 0.6 * a) continue;
    if (o.max_run_on_edge_share >= 0 && RunsOn(left, labels, n, small_disp, edge, o.max_run_on_edge_share)) continue;
    if (!objects.empty()) {  // region 1: the objects taken
      cv::Mat1i taken_any;
      cv::Mat1b(taken_small > 0).convertTo(taken_any, CV_32S, 1.0 / 255);
      const BorderMeeting b = MeetingOf(left, taken_any, 2, small_disp, edge);
      if (MeetsAlongAGoodPart(b.pairs[1], b.perimeter) && b.edges[1] <= 0.5 * b.pairs[1]) continue;
    }
    cv::Mat1b full;
    cv::resize(left, full, image.size(), 0, 0, cv::INTER_NEAREST);
    if (is_strict) full |= c.strict & ~taken;
    full = SnapBorder(full, image, disparity, snap_radius, edge) & ~taken;
    if (o.border_grow > 0) {  // the mixed pixels of the edge go with the object
      const int g = o.border_grow;
      cv::dilate(full, full, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * g + 1, 2 * g + 1}));
      full &= ~taken;
    }
    const int full_area = cv::countNonZero(full);
    if (full_area < o.min_area * total) continue;
    if (!is_strict && full_area > o.max_area * total) continue;
    objects.push_back(full);
    taken |= full;
    taken_small.setTo(static_cast<int>(objects.size()), left);
  }
  std::stable_sort(objects.begin(), objects.end(),
                   [](const cv::Mat1b& a, const cv::Mat1b& b) { return cv::countNonZero(a) > cv::countNonZero(b); });
  for (size_t i = 0; i < objects.size(); ++i) out.setTo(static_cast<int>(i) + 1, objects[i]);
  return out;
}

}  // namespace fa
