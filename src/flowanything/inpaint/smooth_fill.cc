// The default filler ("smooth", docs/realism.md): every fill pixel starts from the colour of the
// nearest source pixel (a Voronoi fill through cv::distanceTransform's labels), smoothed by a
// Gaussian over the fill pixels only, cross-faded with the distance from the sources into a wider
// blur. Sources are the rendered pixels but moving objects (FillInput::not_sources); with
// side_radius > 0, not those on the near side of a depth step next to a disocclusion either
// (LocalFarSideSources).
#include <algorithm>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "flowanything/inpaint/inpainter.h"
#include "flowanything/inpaint/layered_fill.h"

namespace fa {

cv::Mat3b SmoothFill(const FillInput& in, const SmoothFillOptions& o) {
  const cv::Mat1b fill = in.fill != 0;
  cv::Mat3b out = in.image.clone();
  if (cv::countNonZero(fill) == 0) return out;
  const cv::Mat1b inside = in.outside.empty() ? fill : cv::Mat1b(fill & (in.outside == 0));
  cv::Mat1b sources = fill == 0;
  if (o.side_radius > 0 && cv::countNonZero(inside) > 0) sources &= LocalFarSideSources(inside, in.depth, o.side_radius);
  // Moving objects never fill what they uncover.
  if (in.not_sources && !in.not_sources->empty()) sources &= *in.not_sources == 0;
  if (cv::countNonZero(sources) == 0) sources = fill == 0;
  if (cv::countNonZero(sources) == 0) return out;  // nothing to fill from
  // Nearest source of every pixel: distanceTransform labels each zero pixel of its input and gives
  // every other pixel the label of its nearest zero pixel.
  cv::Mat1f dist;
  cv::Mat1i labels;
  cv::distanceTransform(sources == 0, dist, labels, cv::DIST_L2, cv::DIST_MASK_3, cv::DIST_LABEL_PIXEL);
  std::vector<cv::Vec3b> colour_of(static_cast<size_t>(cv::countNonZero(sources)) + 1);
  for (int y = 0; y < sources.rows; ++y)
    for (int x = 0; x < sources.cols; ++x)
      if (sources(y, x)) colour_of[std::min<size_t>(labels(y, x), colour_of.size() - 1)] = in.image(y, x);
  cv::Mat3b nearest = in.image.clone();
  for (int y = 0; y < fill.rows; ++y)
    for (int x = 0; x < fill.cols; ++x)
      if (fill(y, x)) nearest(y, x) = colour_of[std::min<size_t>(labels(y, x), colour_of.size() - 1)];
  // Smoothed over the fill pixels only (normalised convolution): no colour from outside comes in.
  // Near the sources with sigma; far from them (blend_begin .. blend_end px) cross-faded into a
  // wider blur (far_sigma), computed at a quarter of the resolution.
  // Both blurs at a reduced resolution (the Voronoi fill is piecewise constant): a masked blur of
  // the fill at 1/scale, normalised, upsampled bilinearly.
  auto reduced_blur = [&](int scale, double sigma) {
    const cv::Size q((fill.cols + scale - 1) / scale, (fill.rows + scale - 1) / scale);
    cv::Mat3b small;
    cv::Mat1b small_fill;
    cv::resize(nearest, small, q, 0, 0, cv::INTER_AREA);
    cv::resize(fill, small_fill, q, 0, 0, cv::INTER_NEAREST);
    cv::Mat3f fc;
    cv::Mat1f fw;
    MaskedGaussianSums(small, small_fill, sigma / scale, &fc, &fw);
    cv::Mat3f fwc, up;
    cv::merge(std::vector<cv::Mat>{fw, fw, fw}, fwc);
    cv::divide(fc, cv::max(fwc, 1e-6f), fc);
    cv::resize(fc, up, fill.size(), 0, 0, cv::INTER_LINEAR);
    return up;
  };
  const cv::Mat3f near = reduced_blur(2, o.sigma);
  const bool far_fill = o.blend_end > 0 && cv::countNonZero(fill & (dist > o.blend_begin)) > 0;
  const cv::Mat3f far = far_fill ? reduced_blur(4, o.far_sigma) : cv::Mat3f();
  for (int y = 0; y < fill.rows; ++y)
    for (int x = 0; x < fill.cols; ++x) {
      if (!fill(y, x)) continue;
      cv::Vec3f v = near(y, x);
      if (far_fill) {
        const float a = std::clamp(static_cast<float>((dist(y, x) - o.blend_begin) / (o.blend_end - o.blend_begin)), 0.f, 1.f);
        v = v * (1 - a) + far(y, x) * a;
      }
      out(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]), cv::saturate_cast<uchar>(v[2]));
    }
  return out;
}

namespace {

class SmoothInpainter : public Inpainter {
 public:
  explicit SmoothInpainter(const SmoothFillOptions& o) : options_(o) {}
  cv::Mat3b Fill(const cv::Mat3b& image, const cv::Mat1b& hole, const cv::Mat1f& depth) const override {
    const cv::Mat1b none;
    return SmoothFill({image, hole, depth, none}, options_);
  }
  cv::Mat3b FillRegions(const FillInput& in) const override { return SmoothFill(in, options_); }
  std::string Name() const override { return "smooth"; }

 private:
  SmoothFillOptions options_;
};

}  // namespace

std::unique_ptr<Inpainter> MakeSmoothInpainter(const SmoothFillOptions& o) { return std::make_unique<SmoothInpainter>(o); }

}  // namespace fa
