#include "flowanything/inpaint/inpainter.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/photo.hpp>

#include "flowanything/inpaint/layered_fill.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

class OpenCvInpainter : public Inpainter {
 public:
  OpenCvInpainter(int method, std::string name) : method_(method), name_(std::move(name)) {}
  cv::Mat3b Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f&) const override {
    return OpenCvFill(image, hole, method_);
  }
  std::string Name() const override { return name_; }

 private:
  int method_;
  std::string name_;
};

class PullPushInpainter : public Inpainter {
 public:
  cv::Mat3b Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f&) const override {
    if (cv::countNonZero(hole) == 0) return image.clone();
    return PullPushFill(image, hole == 0);  // the image with only its unknown pixels filled
  }
  std::string Name() const override { return "pullpush"; }
};

}  // namespace

cv::Mat3b OpenCvFill(const cv::Mat3b& image, const cv::Mat1b& hole, int method, double radius) {
  if (cv::countNonZero(hole) == 0) return image.clone();
  // OpenCV's methods leave holes at the image corners partly unfilled; a 2-pixel margin marked
  // as hole makes every real pixel interior.
  constexpr int kPad = 2;
  cv::Mat3b padded, filled;
  cv::Mat1b mask;
  cv::copyMakeBorder(image, padded, kPad, kPad, kPad, kPad, cv::BORDER_REPLICATE);
  cv::copyMakeBorder(hole != 0, mask, kPad, kPad, kPad, kPad, cv::BORDER_CONSTANT, cv::Scalar(255));
  cv::inpaint(padded, mask, filled, radius, method);
  cv::Mat3b out = image.clone();
  filled(cv::Rect(kPad, kPad, image.cols, image.rows)).copyTo(out, hole);
  return out;
}

cv::Mat3b PullPushFill(const cv::Mat3b& image, const cv::Mat1b& known) {
  // Level 0: premultiplied colour and weight (1 where known).
  std::vector<cv::Mat3f> colour{cv::Mat3f(image.size())};
  std::vector<cv::Mat1f> weight{cv::Mat1f(image.size())};
  const int cols = image.cols;
  for (int y = 0; y < image.rows; ++y) {
    const uchar* in = image[y][0].val;
    const uchar* k = known[y];
    float* wt = weight[0][y];
    float* c = colour[0][y][0].val;
    for (int x = 0; x < cols; ++x) {
      const float w = k[x] ? 1.f : 0.f;
      wt[x] = w;
      for (int ch = 0; ch < 3; ++ch) c[3 * x + ch] = static_cast<float>(in[3 * x + ch]) * w;
    }
  }
  // Pull: 2x2 box sums, weights clamped to 1 so that well-known cells stay pixel-exact.
  while (colour.back().cols > 1 || colour.back().rows > 1) {
    const cv::Mat3f& c = colour.back();
    const cv::Mat1f& w = weight.back();
    const int cw = (c.cols + 1) / 2, ch = (c.rows + 1) / 2;
    cv::Mat3f nc(ch, cw);  // every cell is written below
    cv::Mat1f nw(ch, cw);
    // Each cell sums its 2x2 block in row-major order from 0 (as accumulating the pixels in scan
    // order did), one cell at a time: colour channels and the weight alike, the values side by side.
    const int pairs = c.cols / 2;
    for (int y = 0; y < ch; ++y) {
      float* oc = nc[y][0].val;
      float* ow = nw[y];
      const bool two_rows = 2 * y + 1 < c.rows;
      const float* c0 = c[2 * y][0].val;
      const float* w0 = w[2 * y];
      const float* c1 = two_rows ? c[2 * y + 1][0].val : c0;
      const float* w1 = two_rows ? w[2 * y + 1] : w0;
      auto pull = [&](auto with_lower) {  // the lower row's pair is added after the upper's
        for (int j = 0; j < pairs; ++j) {
          for (int k = 0; k < 3; ++k) {
            float v = 0.f + c0[6 * j + k] + c0[6 * j + 3 + k];
            if constexpr (with_lower) v = v + c1[6 * j + k] + c1[6 * j + 3 + k];
            oc[3 * j + k] = v;
          }
          float v = 0.f + w0[2 * j] + w0[2 * j + 1];
          if constexpr (with_lower) v = v + w1[2 * j] + w1[2 * j + 1];
          ow[j] = v;
        }
      };
      if (two_rows) pull(std::true_type{});
      else pull(std::false_type{});
      if (c.cols % 2) {  // the last column alone
        const int j = pairs;
        for (int k = 0; k < 3; ++k) oc[3 * j + k] = two_rows ? 0.f + c0[6 * j + k] + c1[6 * j + k] : 0.f + c0[6 * j + k];
        ow[j] = two_rows ? 0.f + w0[2 * j] + w1[2 * j] : 0.f + w0[2 * j];
      }
    }
    for (int y = 0; y < ch; ++y)
      for (int x = 0; x < cw; ++x)
        if (nw(y, x) > 1.f) {
          nc(y, x) /= nw(y, x);
          nw(y, x) = 1.f;
        }
    colour.push_back(nc);
    weight.push_back(nw);
  }
  {  // The coarsest level holds the mean of all known pixels.
    cv::Mat3f& c = colour.back();
    cv::Mat1f& w = weight.back();
    if (w(0, 0) > 0) c(0, 0) /= w(0, 0);
    w(0, 0) = 1.f;
  }
  // Push: each level's missing weight is taken from the (already filled) coarser level.
  for (int l = static_cast<int>(colour.size()) - 2; l >= 0; --l) {
    cv::Mat3f& c = colour[l];
    cv::Mat1f& w = weight[l];
    const cv::Mat3f& up = colour[l + 1];
    for (int y = 0; y < c.rows; ++y) {
      cv::Vec3f* cr = c[y];
      float* wr = w[y];
      const cv::Vec3f* ur = up[y / 2];
      for (int x = 0; x < c.cols; ++x) {
        const float missing = 1.f - std::min(wr[x], 1.f);
        if (missing > 0) cr[x] += ur[x / 2] * missing;
        if (wr[x] > 1.f) cr[x] /= wr[x];
        wr[x] = 1.f;
      }
    }
  }
  cv::Mat3b out = image.clone();
  for (int y = 0; y < image.rows; ++y) {
    const uchar* k = known[y];
    const cv::Vec3f* c = colour[0][y];
    cv::Vec3b* o = out[y];
    for (int x = 0; x < image.cols; ++x)
      if (!k[x]) o[x] = cv::Vec3b(cv::saturate_cast<uchar>(c[x][0]), cv::saturate_cast<uchar>(c[x][1]), cv::saturate_cast<uchar>(c[x][2]));
  }
  return out;
}

std::string InpainterNames() { return "smooth, layered, pullpush, telea, ns, depth, fsr-fast"; }

std::unique_ptr<Inpainter> MakeInpainter(const std::string& name) {
  if (name == "layered" || name.starts_with("layered:")) return MakeLayeredInpainter(LayeredFillOptions::Parse(name), name);
  if (name == "smooth" || name.starts_with("smooth:")) {
    SmoothFillOptions o;
    std::string rest = name.size() > 7 ? name.substr(7) : "";
    size_t pos = 0;
    while (pos < rest.size()) {  // smooth:KEY=V;... with KEY in sr, s, fs, b0, b1, sn
      size_t end = rest.find_first_of(",;", pos);
      if (end == std::string::npos) end = rest.size();
      const std::string item = rest.substr(pos, end - pos);
      const size_t eq = item.find('=');
      double v = 0;
      const std::string value = item.substr(eq == std::string::npos ? item.size() : eq + 1);
      try {
        size_t used = 0;
        v = std::stod(value, &used);
        if (used != value.size()) throw std::invalid_argument("trailing characters");
      } catch (const std::logic_error&) {
        throw OptionError("inpaint", ": '" + item + "' in " + name + " is not KEY=NUMBER");
      }
      const std::string k = item.substr(0, eq);
      if (!std::isfinite(v) || std::abs(v) > 1e6) throw OptionError("inpaint", ": '" + item + "' in " + name + " is out of range");
      if ((k == "sr" || k == "sn") && v != std::floor(v))
        throw OptionError("inpaint", ": '" + item + "' in " + name + ": " + k + " is a whole number");
      if (k == "sr") o.side_radius = static_cast<int>(v);
      else if (k == "s") o.sigma = v;
      else if (k == "b0") o.blend_begin = v;
      else if (k == "b1") o.blend_end = v;
      else if (k == "fs") o.far_sigma = v;
      else if (k == "sn") o.min_source_neighbours = static_cast<int>(v);
      else throw OptionError("inpaint", ": unknown key '" + k + "' in " + name + " (sr, s, fs, b0, b1, sn)");
      pos = end + 1;
    }
    if (!(o.sigma > 0 && o.sigma <= 50) || !(o.far_sigma >= 4 && o.far_sigma <= 200) || o.side_radius < 0 || o.side_radius > 200 || !(o.blend_begin >= 0) ||
        !(o.blend_end == 0 || o.blend_end > o.blend_begin) || o.min_source_neighbours < 0 || o.min_source_neighbours > 8)
      throw OptionError("inpaint", ": " + name + ": need 0 < s <= 50, 4 <= fs <= 200, 0 <= sr <= 200, 0 <= b0 < b1 (or b1 = 0), 0 <= sn <= 8");
    return MakeSmoothInpainter(o);
  }
  if (name == "telea") return std::make_unique<OpenCvInpainter>(cv::INPAINT_TELEA, name);
  if (name == "pullpush") return std::make_unique<PullPushInpainter>();
  if (name == "depth") return MakeDepthAwareInpainter();
  if (name == "ns") return std::make_unique<OpenCvInpainter>(cv::INPAINT_NS, name);
  if (name == "fsr-fast") return MakeXphotoInpainter(name);
  throw OptionError("inpaint", ": unknown inpainter '" + name + "' (" + InpainterNames() + ")");
}

}  // namespace fa
