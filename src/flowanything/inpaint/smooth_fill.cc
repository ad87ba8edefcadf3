// The default filler ("smooth", docs/realism.md): every fill pixel starts from the colour of the
// nearest source pixel (a Voronoi fill through cv::distanceTransform's labels), smoothed by a
// Gaussian over the fill pixels only, cross-faded with the distance from the sources into a wider
// blur. Sources are the rendered pixels but moving objects (FillInput::not_sources) and, where
// there are moving objects, lone specks (fewer than min_source_neighbours sources around them); with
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
  if (in.moving_objects && o.min_source_neighbours > 0) {  // no lone specks beside what they vacate
    cv::Mat1b count;
    cv::boxFilter(sources / 255, count, CV_8U, {3, 3}, {-1, -1}, false, cv::BORDER_CONSTANT);
    const cv::Mat1b solid = sources & (count > o.min_source_neighbours);  // the count includes the pixel
    if (cv::countNonZero(solid) > 0) sources = solid;
  }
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
  // The Voronoi fill, and the sums normalised convolution needs: colour x fill and the fill (0/1).
  cv::Mat3b nearest = in.image.clone();
  cv::Mat3f premultiplied(fill.size());
  cv::Mat1f fill01(fill.size());
  for (int y = 0; y < fill.rows; ++y) {
    const uchar* f = fill[y];
    const int* l = labels[y];
    cv::Vec3b* n = nearest[y];
    cv::Vec3f* c = premultiplied[y];
    float* w = fill01[y];
    for (int x = 0; x < fill.cols; ++x) {
      if (f[x]) n[x] = colour_of[std::min<size_t>(l[x], colour_of.size() - 1)];
      c[x] = f[x] ? cv::Vec3f(n[x]) : cv::Vec3f(0, 0, 0);
      w[x] = f[x] ? 1.f : 0.f;
    }
  }
  // Smoothed over the fill pixels only: near the sources with sigma at half resolution; far from
  // them (blend_begin .. blend_end px) cross-faded into a wider blur (far_sigma) at a quarter (the
  // Voronoi fill is piecewise constant). Normalised convolution at a reduced size: the two sums
  // are averaged down (so no fill pixel is skipped and nothing outside the fill comes in),
  // blurred, divided and upsampled bilinearly; where no fill pixel is within reach the weight is ~0.
  const cv::Size half((fill.cols + 1) / 2, (fill.rows + 1) / 2), quarter((half.width + 1) / 2, (half.height + 1) / 2);
  cv::Mat3f c2, c4;
  cv::Mat1f w2, w4;
  cv::resize(premultiplied, c2, half, 0, 0, cv::INTER_AREA);
  cv::resize(fill01, w2, half, 0, 0, cv::INTER_AREA);
  auto blur_up = [&](cv::Mat3f c, cv::Mat1f w, double sigma, cv::Mat1f* weight) {
    cv::GaussianBlur(c, c, {0, 0}, sigma, sigma, cv::BORDER_CONSTANT);
    cv::GaussianBlur(w, w, {0, 0}, sigma, sigma, cv::BORDER_CONSTANT);
    for (int y = 0; y < c.rows; ++y)
      for (int x = 0; x < c.cols; ++x) c(y, x) /= std::max(w(y, x), 1e-6f);
    cv::Mat3f up;
    cv::resize(c, up, fill.size(), 0, 0, cv::INTER_LINEAR);
    cv::resize(w, *weight, fill.size(), 0, 0, cv::INTER_LINEAR);
    return up;
  };
  cv::Mat1f near_w, far_w;
  const cv::Mat3f near = blur_up(c2.clone(), w2.clone(), o.sigma / 2, &near_w);
  const bool far_fill = o.blend_end > 0 && cv::countNonZero(fill & (dist > o.blend_begin)) > 0;
  cv::Mat3f far;
  if (far_fill) {
    cv::resize(c2, c4, quarter, 0, 0, cv::INTER_AREA);
    cv::resize(w2, w4, quarter, 0, 0, cv::INTER_AREA);
    far = blur_up(c4, w4, o.far_sigma / 4, &far_w);
  }
  for (int y = 0; y < fill.rows; ++y)
    for (int x = 0; x < fill.cols; ++x) {
      if (!fill(y, x)) continue;
      cv::Vec3f v = near_w(y, x) > 1e-3f ? near(y, x) : cv::Vec3f(nearest(y, x));
      if (far_fill && far_w(y, x) > 1e-3f) {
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
