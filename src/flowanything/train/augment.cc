#include "flowanything/train/augment.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "flowanything/train/colour_jitter.h"
#include "flowanything/train/sparse_resize.h"
#include "flowanything/util/error.h"

namespace fa::train {
namespace {

// numpy's randint(lo, hi): uniform in [lo, hi), hi > lo.
int RandInt(Rng& rng, int lo, int hi) {
  const int v = lo + static_cast<int>(std::floor(rng.Uniform01() * (hi - lo)));
  return std::min(v, hi - 1);
}

struct Work {
  cv::Mat3b img1, img2;
  cv::Mat2f flow;
  cv::Mat1f valid;
};

// Colour: asymmetric with probability `asymmetric_prob` (one jitter per image), else one jitter on
// img1 stacked over img2, so that contrast's mean is the pair's (FlowAugmentor.color_transform).
void ColourTransform(Work& w, Rng& rng, double asymmetric_prob, double b, double c, double s, double h) {
  if (asymmetric_prob > 0 && rng.Uniform01() < asymmetric_prob) {
    const ColorJitterParams p1 = DrawColorJitter(rng, b, c, s, h);
    ApplyColorJitter(w.img1, p1);
    const ColorJitterParams p2 = DrawColorJitter(rng, b, c, s, h);
    ApplyColorJitter(w.img2, p2);
    return;
  }
  cv::Mat3b stack;
  cv::vconcat(w.img1, w.img2, stack);
  ApplyColorJitter(stack, DrawColorJitter(rng, b, c, s, h));
  stack.rowRange(0, w.img1.rows).copyTo(w.img1);
  stack.rowRange(w.img1.rows, stack.rows).copyTo(w.img2);
}

// eraser_transform: 1 or 2 boxes of img2 painted in img2's mean colour (truncated to uint8, as numpy
// assigns a float array into uint8), top-left uniform in the image, sides in [50, 100).
void Eraser(Work& w, Rng& rng, double prob) {
  const int ht = w.img1.rows, wd = w.img1.cols;
  if (!(rng.Uniform01() < prob)) return;
  const cv::Scalar m = cv::mean(w.img2);
  const cv::Vec3b colour(static_cast<uchar>(m[0]), static_cast<uchar>(m[1]), static_cast<uchar>(m[2]));
  const int boxes = RandInt(rng, 1, 3);
  for (int i = 0; i < boxes; ++i) {
    const int x0 = RandInt(rng, 0, wd), y0 = RandInt(rng, 0, ht);
    const int dx = RandInt(rng, 50, 100), dy = RandInt(rng, 50, 100);
    const cv::Rect box = cv::Rect(x0, y0, dx, dy) & cv::Rect(0, 0, wd, ht);
    w.img2(box).setTo(colour);
  }
}

void HFlip(Work& w) {
  cv::flip(w.img1, w.img1, 1);
  cv::flip(w.img2, w.img2, 1);
  cv::flip(w.flow, w.flow, 1);
  cv::flip(w.valid, w.valid, 1);
  w.flow.forEach([](cv::Vec2f& f, const int*) { f[0] = -f[0]; });
}

void VFlip(Work& w) {
  cv::flip(w.img1, w.img1, 0);
  cv::flip(w.img2, w.img2, 0);
  cv::flip(w.flow, w.flow, 0);
  cv::flip(w.valid, w.valid, 0);
  w.flow.forEach([](cv::Vec2f& f, const int*) { f[1] = -f[1]; });
}

// Zero padding at the bottom / right up to the crop (SEA-RAFT's sparse augmentor).
void PadTo(Work& w, int ch, int cw) {
  const int pb = std::max(0, ch - w.img1.rows), pr = std::max(0, cw - w.img1.cols);
  if (pb == 0 && pr == 0) return;
  cv::copyMakeBorder(w.img1, w.img1, 0, pb, 0, pr, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  cv::copyMakeBorder(w.img2, w.img2, 0, pb, 0, pr, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  cv::copyMakeBorder(w.flow, w.flow, 0, pb, 0, pr, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  cv::copyMakeBorder(w.valid, w.valid, 0, pb, 0, pr, cv::BORDER_CONSTANT, cv::Scalar::all(0));
}

TrainSample Crop(const Work& w, int y0, int x0, int ch, int cw, bool dense_rule) {
  const cv::Rect r(x0, y0, cw, ch);
  TrainSample t;
  t.img1 = w.img1(r).clone();
  t.img2 = w.img2(r).clone();
  t.flow = w.flow(r).clone();
  t.valid = w.valid(r).clone();
  if (dense_rule) {
    // FlowDataset.__getitem__ computes the dense valid after augmentation: |u|, |v| < 1000.
    for (int y = 0; y < t.flow.rows; ++y)
      for (int x = 0; x < t.flow.cols; ++x) {
        const cv::Vec2f f = t.flow(y, x);
        if (!(std::abs(f[0]) < 1000.f && std::abs(f[1]) < 1000.f)) t.valid(y, x) = 0.f;
        if (t.valid(y, x) == 0.f) t.flow(y, x) = cv::Vec2f(0.f, 0.f);
      }
  }
  return t;
}

TrainSample Dense(Work w, const AugmentOptions& o, Rng& rng) {
  if (o.color_jitter) ColourTransform(w, rng, o.asymmetric_color_prob, 0.4, 0.4, 0.4, 0.5 / 3.14);
  Eraser(w, rng, o.eraser_prob);
  const int ht = w.img1.rows, wd = w.img1.cols;
  const double min_scale = std::max((o.crop_h + 8) / static_cast<double>(ht), (o.crop_w + 8) / static_cast<double>(wd));
  const double scale = std::pow(2.0, rng.Uniform(o.min_scale, o.max_scale));
  double sx = scale, sy = scale;
  if (rng.Uniform01() < o.stretch_prob) {
    sx *= std::pow(2.0, rng.Uniform(-o.max_stretch, o.max_stretch));
    sy *= std::pow(2.0, rng.Uniform(-o.max_stretch, o.max_stretch));
  }
  sx = std::max(sx, min_scale);
  sy = std::max(sy, min_scale);
  // Deviation: the official code crashes on an image smaller than the crop when the resize is not
  // drawn; here such an image is always resized (by at least min_scale).
  const bool resize = rng.Uniform01() < o.spatial_prob || ht < o.crop_h || wd < o.crop_w;
  if (resize) {
    cv::resize(w.img1, w.img1, cv::Size(), sx, sy, cv::INTER_LINEAR);
    cv::resize(w.img2, w.img2, cv::Size(), sx, sy, cv::INTER_LINEAR);
    cv::resize(w.flow, w.flow, cv::Size(), sx, sy, cv::INTER_LINEAR);
    w.flow.forEach([&](cv::Vec2f& f, const int*) { f = cv::Vec2f(static_cast<float>(f[0] * sx), static_cast<float>(f[1] * sy)); });
    // Our extension for masked GT (generated datasets): a resized pixel stays valid only where every
    // source pixel it interpolates was valid (invalid flow is 0 and would bias the blend).
    cv::Mat1f v;
    cv::resize(w.valid, v, cv::Size(), sx, sy, cv::INTER_LINEAR);
    const cv::Mat1b all_valid = v > 0.999f;  // 255 / 0
    all_valid.convertTo(w.valid, CV_32F, 1.0 / 255.0);
  }
  if (o.do_flip) {
    if (rng.Uniform01() < o.h_flip_prob) HFlip(w);
    if (rng.Uniform01() < o.v_flip_prob) VFlip(w);
  }
  // SEA-RAFT: the crop is at 0 when the image already has the crop size (RAFT's randint would fail).
  const int y0 = w.img1.rows > o.crop_h ? RandInt(rng, 0, w.img1.rows - o.crop_h) : 0;
  const int x0 = w.img1.cols > o.crop_w ? RandInt(rng, 0, w.img1.cols - o.crop_w) : 0;
  return Crop(w, y0, x0, o.crop_h, o.crop_w, true);
}

TrainSample Sparse(Work w, const AugmentOptions& o, Rng& rng) {
  if (o.color_jitter) ColourTransform(w, rng, 0.0, 0.3, 0.3, 0.3, 0.3 / 3.14);
  Eraser(w, rng, o.eraser_prob);
  const int ht = w.img1.rows, wd = w.img1.cols;
  const double min_scale = std::max((o.crop_h + 1) / static_cast<double>(ht), (o.crop_w + 1) / static_cast<double>(wd));
  const double scale = std::pow(2.0, rng.Uniform(o.min_scale, o.max_scale));
  const double sx = std::max(scale, min_scale), sy = std::max(scale, min_scale);
  if (rng.Uniform01() < o.spatial_prob) {
    cv::resize(w.img1, w.img1, cv::Size(), sx, sy, cv::INTER_LINEAR);
    cv::resize(w.img2, w.img2, cv::Size(), sx, sy, cv::INTER_LINEAR);
    ResizeSparseFlowMap(w.flow, w.valid, sx, sy, &w.flow, &w.valid);
  }
  if (o.do_flip && rng.Uniform01() < o.h_flip_prob) HFlip(w);
  PadTo(w, o.crop_h, o.crop_w);
  const int margin_y = 20, margin_x = 50;
  int y0 = RandInt(rng, 0, w.img1.rows - o.crop_h + margin_y);
  int x0 = RandInt(rng, -margin_x, w.img1.cols - o.crop_w + margin_x);
  y0 = std::clamp(y0, 0, w.img1.rows - o.crop_h);
  x0 = std::clamp(x0, 0, w.img1.cols - o.crop_w);
  return Crop(w, y0, x0, o.crop_h, o.crop_w, false);
}

}  // namespace

void AugmentOptions::Check() const {
  if (crop_h < 8 || crop_w < 8 || crop_h > 16384 || crop_w > 16384)
    throw OptionError("crop", ": " + std::to_string(crop_h) + "x" + std::to_string(crop_w) + " is outside 8..16384 per side");
  if (!(std::isfinite(min_scale) && std::isfinite(max_scale) && min_scale <= max_scale && min_scale >= -8 && max_scale <= 8))
    throw OptionError("scale", ": need -8 <= min_scale <= max_scale <= 8");
  if (!(max_stretch >= 0 && max_stretch <= 4)) throw OptionError("max_stretch", ": must be in [0, 4]");
  const std::pair<const char*, double> probs[] = {{"spatial_prob", spatial_prob},   {"stretch_prob", stretch_prob},
                                                  {"h_flip_prob", h_flip_prob},     {"v_flip_prob", v_flip_prob},
                                                  {"asymmetric_color_prob", asymmetric_color_prob},
                                                  {"eraser_prob", eraser_prob}};
  for (const auto& [name, p] : probs)
    if (!(p >= 0 && p <= 1)) throw OptionError(name, ": " + std::to_string(p) + " is not a probability in [0, 1]");
}

AugmentOptions DefaultAugmentFor(const std::string& kind, int crop_h, int crop_w) {
  AugmentOptions o;
  o.crop_h = crop_h;
  o.crop_w = crop_w;
  auto range = [&](double lo, double hi) { o.min_scale = lo, o.max_scale = hi; };
  if (kind == "chairs") range(-0.1, 1.0);
  else if (kind == "things" || kind == "things-clean") range(-0.4, 0.8);
  else if (kind.starts_with("sintel")) range(-0.2, 0.6);
  else if (kind == "kitti") range(-0.3, 0.5);
  else if (kind == "hd1k") range(-0.5, 0.2);
  else if (kind == "spring") range(-1.0, -0.8);
  else range(-0.2, 0.5);  // fa / generated: our choice, between the Sintel and KITTI ranges
  return o;
}

TrainSample Augment(const RawSample& raw, const AugmentOptions& o, Rng& rng) {
  if (raw.img1.empty() || raw.img1.size() != raw.img2.size() || raw.flow.size() != raw.img1.size() ||
      raw.valid.size() != raw.img1.size())
    throw Error("Augment: the images, flow and valid of a sample must have one size");
  Work w{raw.img1.clone(), raw.img2.clone(), raw.flow.clone(), raw.valid.clone()};
  if (!o.enabled) {  // centre crop, zero padding where smaller
    PadTo(w, o.crop_h, o.crop_w);
    return Crop(w, (w.img1.rows - o.crop_h) / 2, (w.img1.cols - o.crop_w) / 2, o.crop_h, o.crop_w, !raw.sparse);
  }
  return raw.sparse ? Sparse(std::move(w), o, rng) : Dense(std::move(w), o, rng);
}

}  // namespace fa::train
