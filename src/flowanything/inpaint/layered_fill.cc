#include "flowanything/inpaint/layered_fill.h"

#include <algorithm>
#include <vector>

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "flowanything/util/error.h"

namespace fa {

void LayeredFillOptions::Check() const {
  if (!(telea_radius >= 1 && telea_radius <= 50)) throw Error("layered fill: telea_radius must be in [1, 50] px");
  if (!(inside_sigma > 0 && inside_sigma <= 50)) throw Error("layered fill: inside_sigma must be in (0, 50] px");
  if (side_radius < 1 || side_radius > 200) throw Error("layered fill: side_radius must be in 1..200 px");
  if (!(outside_radius >= 1 && outside_radius <= 50)) throw Error("layered fill: outside_radius must be in [1, 50] px");
  if (!(blend_begin >= 0 && blend_end > blend_begin)) throw Error("layered fill: need 0 <= blend_begin < blend_end");
  if (!(inside_blend_begin >= 0 && (inside_blend_end == 0 || inside_blend_end > inside_blend_begin)))
    throw Error("layered fill: need 0 <= inside_blend_begin < inside_blend_end (or inside_blend_end 0)");
}

LayeredFillOptions LayeredFillOptions::Parse(const std::string& spec) {
  LayeredFillOptions o;
  const size_t colon = spec.find(':');
  if (colon == std::string::npos) return o;
  std::string rest = spec.substr(colon + 1);
  size_t pos = 0;
  while (pos < rest.size()) {
    size_t end = rest.find_first_of(",;", pos);
    if (end == std::string::npos) end = rest.size();
    const std::string item = rest.substr(pos, end - pos);
    const size_t eq = item.find('=');
    if (eq == std::string::npos) throw OptionError("inpaint", " " + spec + ": expected KEY=VALUE, got '" + item + "'");
    const std::string k = item.substr(0, eq);
    double v = 0;
    try {
      v = std::stod(item.substr(eq + 1));
    } catch (const std::logic_error&) {
      throw OptionError("inpaint", " " + spec + ": '" + item + "' is not a number");
    }
    if (k == "r") o.telea_radius = v;
    else if (k == "or") o.outside_radius = v;
    else if (k == "b0") o.blend_begin = v;
    else if (k == "b1") o.blend_end = v;
    else if (k == "ib0") o.inside_blend_begin = v;
    else if (k == "ib1") o.inside_blend_end = v;
    else if (k == "ins") o.inside_ns = v != 0;
    else if (k == "ons") o.outside_ns = v != 0;
    else if (k == "sr") o.side_radius = static_cast<int>(v);
    else if (k == "is") o.inside_sigma = v;
    else if (k == "ohr") o.outside_half_res = v != 0;
    else throw OptionError("inpaint", " " + spec + ": unknown key '" + k + "' (r, or, ohr, b0, b1, ib0, ib1, is, ins, ons, sr)");
    pos = end + 1;
  }
  o.Check();
  return o;
}

cv::Mat3b SmoothPyramidFill(const cv::Mat3b& image, const cv::Mat1b& known) {
  // Level 0: premultiplied colour and weight.
  std::vector<cv::Mat3f> c(1);
  std::vector<cv::Mat1f> w(1);
  known.convertTo(w[0], CV_32F);
  w[0] = cv::min(w[0], 1.f);
  image.convertTo(c[0], CV_32F);
  {
    cv::Mat3f wc;
    cv::merge(std::vector<cv::Mat>{w[0], w[0], w[0]}, wc);
    c[0] = c[0].mul(wc);
  }
  while (c.back().cols > 4 && c.back().rows > 4) {
    cv::Mat3f nc;
    cv::Mat1f nw;
    cv::pyrDown(c.back(), nc);
    cv::pyrDown(w.back(), nw);
    c.push_back(nc);
    w.push_back(nw);
  }
  // Coarsest level: normalised; cells without weight take the mean of all known pixels.
  const cv::Scalar mean = cv::mean(image, known);
  cv::Mat3f f(c.back().size());
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) {
      const float ww = w.back()(y, x);
      f(y, x) = ww > 1e-6f ? c.back()(y, x) / ww : cv::Vec3f(mean[0], mean[1], mean[2]);
    }
  // Push: a level's own normalised value where it has weight, the coarser fill where it has not.
  for (int l = static_cast<int>(c.size()) - 2; l >= 0; --l) {
    cv::Mat3f up;
    cv::pyrUp(f, up, c[l].size());
    f = cv::Mat3f(c[l].size());
    for (int y = 0; y < f.rows; ++y)
      for (int x = 0; x < f.cols; ++x) {
        const float ww = w[l](y, x);
        // Confidence: full at a weight of 1/4 (a quarter of the kernel known), none at 0.
        const float a = std::min(1.f, 4.f * ww);
        f(y, x) = a > 0 ? c[l](y, x) / std::max(ww, 1e-6f) * a + up(y, x) * (1 - a) : up(y, x);
      }
  }
  cv::Mat3b out = image.clone();
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x)
      if (!known(y, x)) {
        const cv::Vec3f v = f(y, x);
        out(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]), cv::saturate_cast<uchar>(v[2]));
      }
  return out;
}

cv::Mat1b LocalFarSideSources(const cv::Mat1b& fill_in, const cv::Mat1f& depth, int radius) {
  const cv::Mat1b fill = fill_in != 0;
  cv::Mat1b known = fill == 0;
  if (cv::countNonZero(fill) == 0) return known;
  cv::Mat1b grown, band;
  cv::dilate(fill, grown, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  const cv::Mat1b border = grown & known & (depth > 0);
  // Disparity of the border pixels: the nearest (largest) and farthest (smallest) within the window.
  cv::Mat1f near(depth.size(), 0.f), far(depth.size(), 1e30f);
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x)
      if (border(y, x)) near(y, x) = far(y, x) = 1.f / depth(y, x);
  const cv::Mat k = cv::getStructuringElement(cv::MORPH_RECT, {2 * radius + 1, 2 * radius + 1});
  cv::dilate(near, near, k);
  cv::erode(far, far, k, {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(1e30f));
  cv::dilate(fill, band, k);
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x) {
      if (!known(y, x) || !band(y, x) || !(depth(y, x) > 0) || !(far(y, x) < 1e29f)) continue;
      const float pn = near(y, x), pf = far(y, x);
      if (pn < 1.1f * pf) continue;  // no depth step nearby
      if (1.f / depth(y, x) > 0.5f * (pn + pf)) known(y, x) = 0;
    }
  return known;
}

namespace {

// OpenCV's fill of radius r at half resolution (a quarter of the pixels, radius r/2), upsampled,
// with the pixels within 3 px of the known ones refilled at full resolution (radius 3).
cv::Mat3b HalfResolutionFill(const cv::Mat3b& image, const cv::Mat1b& hole, int method, double radius) {
  if (image.cols < 16 || image.rows < 16) return OpenCvFill(image, hole, method, radius);
  const cv::Size half((image.cols + 1) / 2, (image.rows + 1) / 2);
  cv::Mat3b small;
  cv::Mat1f hole_f;
  cv::resize(image, small, half, 0, 0, cv::INTER_AREA);
  cv::Mat1b h = hole != 0;
  h.convertTo(hole_f, CV_32F, 1.0 / 255);
  cv::resize(hole_f, hole_f, half, 0, 0, cv::INTER_AREA);
  const cv::Mat1b small_hole = hole_f > 0;  // any unknown pixel makes the cell unknown
  const cv::Mat3b small_filled = OpenCvFill(small, small_hole, method, std::max(1.0, radius / 2));
  cv::Mat3b up;
  cv::resize(small_filled, up, image.size(), 0, 0, cv::INTER_LINEAR);
  cv::Mat3b guess = image.clone();
  up.copyTo(guess, h);
  cv::Mat1f dist;
  cv::distanceTransform(h, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  const cv::Mat1b band = h & (dist <= 3.f);
  return OpenCvFill(guess, band, method, 3.0);
}

// Gaussian blur of image over the pixels of `region` only (normalised convolution).
cv::Mat3b MaskedGaussian(const cv::Mat3b& image, const cv::Mat1b& region, double sigma) {
  cv::Mat3f c;
  cv::Mat1f w;
  image.convertTo(c, CV_32F);
  region.convertTo(w, CV_32F, 1.0 / 255);
  cv::Mat3f cw;
  cv::merge(std::vector<cv::Mat>{w, w, w}, cw);
  c = c.mul(cw);
  cv::GaussianBlur(c, c, {0, 0}, sigma, sigma, cv::BORDER_CONSTANT);
  cv::GaussianBlur(w, w, {0, 0}, sigma, sigma, cv::BORDER_CONSTANT);
  cv::Mat3b out = image.clone();
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x)
      if (region(y, x) && w(y, x) > 1e-6f) {
        const cv::Vec3f v = c(y, x) / w(y, x);
        out(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]), cv::saturate_cast<uchar>(v[2]));
      }
  return out;
}

// near * (1 - a) + far * a with a linear in the distance from the pixels outside `region`:
// 0 up to `begin` px, 1 from `end` px.
cv::Mat3b Blend(const cv::Mat3b& near, const cv::Mat3b& far, const cv::Mat1b& region, double begin, double end) {
  cv::Mat1f dist;
  cv::distanceTransform(region != 0, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::Mat3b out = near.clone();
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      if (!region(y, x)) continue;
      const float a = std::clamp(static_cast<float>((dist(y, x) - begin) / (end - begin)), 0.f, 1.f);
      const cv::Vec3f v = cv::Vec3f(near(y, x)) * (1 - a) + cv::Vec3f(far(y, x)) * a;
      out(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]), cv::saturate_cast<uchar>(v[2]));
    }
  return out;
}

}  // namespace

cv::Mat3b LayeredFill(const FillInput& in, const LayeredFillOptions& o) {
  o.Check();
  const cv::Mat1b fill = in.fill != 0;
  cv::Mat3b out = in.image.clone();
  if (cv::countNonZero(fill) == 0) return out;
  const cv::Mat1b outside = in.outside.empty() ? cv::Mat1b(fill.size(), uchar(0)) : cv::Mat1b((in.outside != 0) & fill);
  const cv::Mat1b inside = fill & ~outside;
  // 1. Out of frame, from every rendered pixel: Telea (or NS) cross-faded into the smooth fill
  //    with the distance from the rendered pixels. Disocclusions get a quick pull-push guess first
  //    so that OpenCV's (costly) fill runs over the out-of-frame pixels only.
  if (cv::countNonZero(outside) > 0) {
    cv::Mat3b guess = out;
    if (cv::countNonZero(inside) > 0) {
      guess = out.clone();
      PullPushFill(out, fill == 0).copyTo(guess, inside);
    }
    const cv::Mat3b near = o.outside_half_res ? HalfResolutionFill(guess, outside, o.outside_ns ? cv::INPAINT_NS : cv::INPAINT_TELEA, o.outside_radius)
                                              : OpenCvFill(guess, outside, o.outside_ns ? cv::INPAINT_NS : cv::INPAINT_TELEA, o.outside_radius);
    const cv::Mat3b smooth = SmoothPyramidFill(out, fill == 0);
    Blend(near, smooth, outside, o.blend_begin, o.blend_end).copyTo(out, outside);
  }
  // 2. Disocclusions from the far side of their border only: the near-side pixels around them
  //    (FarSideSources) count as unknown, so Telea (or NS) marches in from the far side; the
  //    out-of-frame fills are not sources.
  if (cv::countNonZero(inside) > 0) {
    const cv::Mat1b sources = LocalFarSideSources(inside, in.depth, o.side_radius) & ~outside;
    const cv::Mat3b filled = OpenCvFill(out, sources == 0, o.inside_ns ? cv::INPAINT_NS : cv::INPAINT_TELEA, o.telea_radius);
    if (o.inside_blend_end > 0) {
      // Smoothing over the disocclusion's own pixels only: no colour from outside it comes in.
      const cv::Mat3b smooth = MaskedGaussian(filled, inside, o.inside_sigma);
      Blend(filled, smooth, sources == 0, o.inside_blend_begin, o.inside_blend_end).copyTo(out, inside);
    } else {
      filled.copyTo(out, inside);
    }
  }
  return out;
}

namespace {

class LayeredInpainter : public Inpainter {
 public:
  LayeredInpainter(const LayeredFillOptions& o, std::string name) : options_(o), name_(std::move(name)) { options_.Check(); }
  cv::Mat3b Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f& depth) const override {
    const cv::Mat1b none;
    return LayeredFill({image, hole, depth, none}, options_);
  }
  cv::Mat3b FillRegions(const FillInput& in) const override { return LayeredFill(in, options_); }
  std::string Name() const override { return name_; }

 private:
  LayeredFillOptions options_;
  std::string name_;
};

}  // namespace

std::unique_ptr<Inpainter> MakeLayeredInpainter(const LayeredFillOptions& options, const std::string& name) {
  return std::make_unique<LayeredInpainter>(options, name);
}

}  // namespace fa
