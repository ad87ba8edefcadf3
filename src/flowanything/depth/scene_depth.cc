#include "flowanything/depth/scene_depth.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <limits>
#include <vector>


#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/util/enum_names.h"
#include "flowanything/util/error.h"
#include "flowanything/util/path.h"

namespace fa {

DepthKind ParseDepthKind(const std::string& name) { return EnumFromName(kDepthKindNames, name, "depth_kind", "kind"); }

const char* DepthKindName(DepthKind kind) { return EnumToName(kDepthKindNames, kind); }

cv::Mat1f ReadDepthFile(const std::string& path, DepthKind kind) {
  cv::Mat m;
  if (LowerExtension(path) == ".pfm") {
    m = ReadPfm(path);
  } else {
    m = DecodeImageFile(path);
  }
  if (m.channels() == 3 || m.channels() == 4) {
    std::vector<cv::Mat> ch;
    cv::split(m, ch);
    if (cv::norm(ch[0], ch[1], cv::NORM_INF) != 0 || cv::norm(ch[0], ch[2], cv::NORM_INF) != 0)
      throw FileError(path, "depth map has colour channels; expected one channel (or grey stored as RGB)");
    m = ch[0];
  } else if (m.channels() != 1) {
    throw FileError(path, "depth map must have one channel");
  }
  cv::Mat1f out;
  m.convertTo(out, CV_32F);
  if (m.depth() == CV_16U && kind != DepthKind::kInverse) out.setTo(std::numeric_limits<float>::quiet_NaN(), m == 65535);
  return out;
}

void FillFromFarthestNeighbour(cv::Mat1f& p, cv::Mat1b& valid) {
  const int w = p.cols, h = p.rows;
  std::vector<int> ring, next;
  auto is_frontier = [&](int x, int y) {
    if (valid(y, x)) return false;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int xx = x + dx, yy = y + dy;
        if (xx >= 0 && yy >= 0 && xx < w && yy < h && valid(yy, xx)) return true;
      }
    return false;
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (is_frontier(x, y)) ring.push_back(y * w + x);
  std::vector<float> values;
  cv::Mat1b queued = valid.clone();
  for (int i : ring) queued(i / w, i % w) = 1;
  while (!ring.empty()) {
    // Values of a ring come only from pixels valid before it, so the result is order-free.
    values.resize(ring.size());
    for (size_t i = 0; i < ring.size(); ++i) {
      const int x = ring[i] % w, y = ring[i] / w;
      float best = std::numeric_limits<float>::infinity();
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx >= 0 && yy >= 0 && xx < w && yy < h && valid(yy, xx)) best = std::min(best, p(yy, xx));
        }
      values[i] = best;
    }
    next.clear();
    for (size_t i = 0; i < ring.size(); ++i) {
      const int x = ring[i] % w, y = ring[i] / w;
      p(y, x) = values[i];
      valid(y, x) = 1;
    }
    for (int i : ring) {
      const int x = i % w, y = i / w;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx >= 0 && yy >= 0 && xx < w && yy < h && !queued(yy, xx)) {
            queued(yy, xx) = 1;
            next.push_back(yy * w + xx);
          }
        }
    }
    ring.swap(next);
  }
}

SceneDepth CompleteDepthByColour(const cv::Mat3b& image, const SceneDepth& depth, int radius) {
  if (depth.known.empty() || radius <= 0) return depth;
  if (image.size() != depth.disparity.size()) throw Error("depth completion: image and depth sizes differ");
  SceneDepth out = depth;
  out.disparity = depth.disparity.clone();
  out.known = depth.known.clone();
  const int w = image.cols, h = image.rows;
  long still = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (depth.known(y, x)) continue;
      const cv::Vec3b c = image(y, x);
      int best = INT_MAX;
      float p = 0;
      for (int yy = std::max(0, y - radius); yy <= std::min(h - 1, y + radius); ++yy)
        for (int xx = std::max(0, x - radius); xx <= std::min(w - 1, x + radius); ++xx) {
          if (!depth.known(yy, xx)) continue;
          const cv::Vec3b q = image(yy, xx);
          const int d = std::abs(c[0] - q[0]) + std::abs(c[1] - q[1]) + std::abs(c[2] - q[2]);
          const float pq = depth.disparity(yy, xx);
          if (d < best || (d == best && pq < p)) best = d, p = pq;
        }
      if (best == INT_MAX) {
        ++still;
        continue;
      }
      out.disparity(y, x) = p;
      out.known(y, x) = 1;
    }
  if (still == 0) out.known = cv::Mat1b();
  return out;
}

SceneDepth MakeSceneDepth(const cv::Mat1f& raw, DepthKind kind, double scale, const std::string& source) {
  if (raw.empty()) throw FileError(source, "empty depth map");
  if (!(scale > 0) || !std::isfinite(scale)) throw OptionError("depth_scale", ": must be a positive number");
  SceneDepth out;
  out.metric = kind != DepthKind::kInverse;
  cv::Mat1f p(raw.size());
  cv::Mat1b valid(raw.size());
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double lo[4] = {kInf, kInf, kInf, kInf}, hi[4] = {-kInf, -kInf, -kInf, -kInf};  // four lanes: no chain
  std::vector<double> q_lo(raw.cols), q_hi(raw.cols);  // a row's valid q, else +inf / -inf
  int invalid = 0;
  const bool inverse_of_depth = kind == DepthKind::kDepth;
  const int cols = raw.cols;  // a local: the byte stores below could alias raw.cols
  for (int y = 0; y < raw.rows; ++y) {
    const float* r = raw[y];
    float* pr = p[y];
    uchar* vr = valid[y];
    for (int x = 0; x < cols; ++x) {  // without branches (everything computed, then selects): it vectorises
      const double v = static_cast<double>(r[x]) * scale;
      const double inv = 1.0 / v;
      const double q = inverse_of_depth ? inv : v;
      const float qf = static_cast<float>(q);
      const bool ok = (v - v == 0) & (v > 0) & (q - q == 0) & (q > 0);  // x - x == 0: finite
      vr[x] = ok;
      pr[x] = ok ? qf : 0.f;
      q_lo[x] = ok ? q : kInf;
      q_hi[x] = ok ? q : -kInf;
      invalid += !ok;
    }
    // The range: the minimum and maximum do not depend on the order (no NaN, no zero among them).
    int x = 0;
    for (; x + 4 <= cols; x += 4)
      for (int k = 0; k < 4; ++k) lo[k] = std::min(lo[k], q_lo[x + k]), hi[k] = std::max(hi[k], q_hi[x + k]);
    for (; x < cols; ++x) lo[0] = std::min(lo[0], q_lo[x]), hi[0] = std::max(hi[0], q_hi[x]);
  }
  const double lo_all = std::min(std::min(lo[0], lo[1]), std::min(lo[2], lo[3]));
  const double hi_all = std::max(std::max(hi[0], hi[1]), std::max(hi[2], hi[3]));
  if (invalid == static_cast<int>(raw.total()))
    throw FileError(source, "depth map has no valid value (all zero, negative, NaN or inf)");
  out.invalid_fraction = static_cast<double>(invalid) / raw.total();
  if (invalid > 0) {
    // Relative inverse depth is often normalised so that the farthest content is 0: its invalid
    // values are filled as before and count as known (docs/method.md "Missing depth").
    if (kind != DepthKind::kInverse) out.known = valid.clone();
    FillFromFarthestNeighbour(p, valid);
  }

  if (kind == DepthKind::kInverse) {
    out.p_min = kRelativePMin;
    out.p_max = kRelativePMax;
    const double span = hi_all - lo_all;
    for (float& v : p) {
      v = span > 0 ? static_cast<float>(kRelativePMin + (v - lo_all) / span * (kRelativePMax - kRelativePMin))
                   : static_cast<float>(kRelativePMax);
    }
  } else {
    out.p_max = hi_all;
    // A scene of one depth still needs a plane range; its content sits exactly on plane 0.
    out.p_min = hi_all > lo_all * (1 + 1e-6) ? lo_all : hi_all * 0.5;
  }
  out.disparity = p;
  return out;
}

}  // namespace fa
