#include "flowanything/dataset/pair_generator.h"

#include <chrono>
#include <cmath>

#include "flowanything/mpi/rgbd_mpi.h"
#include "flowanything/render/renderer.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Largest translation a motion of these options can have, in scene units.
double MaxTranslation(const GeneratorOptions& o, double scale) {
  if (o.motion) return cv::norm(o.motion->t);
  return o.ranges.MaxTranslation() * scale;
}

}  // namespace

ImageScene::ImageScene(cv::Mat3b image, SceneDepth depth, const Intrinsics& intrinsics, const GeneratorOptions& options)
    : image_(std::move(image)), depth_(std::move(depth)), intrinsics_(intrinsics), options_(options),
      inpainter_(MakeInpainter(options.inpainter)) {
  if (image_.size() != depth_.disparity.size()) throw Error("image and depth sizes differ");
  const auto t0 = std::chrono::steady_clock::now();
  RgbdMpiOptions mo;
  mo.planes = options.planes;
  const double focal = std::max(intrinsics.fx, intrinsics.fy);
  const double max_t = MaxTranslation(options, depth_.NearestDepth());
  mo.background_band = BackgroundBandFor(focal, max_t, depth_.p_min, depth_.p_max, image_.cols, image_.rows);
  mo.parallax_per_disparity = focal * max_t;
  mpi_ = BuildRgbdMpi(image_, depth_.disparity, depth_.p_min, depth_.p_max, mo);
  mpi_ms_ = MsSince(t0);
}

Rigid3 ImageScene::MotionFor(uint64_t seed) const {
  if (options_.motion) return *options_.motion;
  Rng rng(seed);
  return SampleMotion(options_.ranges, depth_.NearestDepth(), rng);
}

Pair ImageScene::Render(const Rigid3& motion, StageTimes* times) const {
  const auto t0 = std::chrono::steady_clock::now();
  const ViewPair views = ViewPair::Same(intrinsics_, image_.cols, image_.rows, motion);
  const TargetView target = RenderTarget(mpi_, views);
  const SourceView source = RenderSource(mpi_, views);
  const double step = (depth_.p_max - depth_.p_min) / (options_.planes - 1);
  Pair pair;
  pair.motion = motion;
  pair.img1 = image_;
  pair.flow = source.flow;
  pair.valid = source.valid;
  pair.occ = OcclusionMask(source, target, 1.5 * step);
  pair.hole = target.coverage < options_.hole_coverage;
  pair.hole /= 255;
  pair.depth2 = target.depth.clone();
  pair.depth2.setTo(0, pair.hole);
  cv::divide(1.0, depth_.disparity, pair.depth1);
  const auto t1 = std::chrono::steady_clock::now();
  pair.img2 = inpainter_->Fill(TargetImage(target), pair.hole, pair.depth2);
  pair.stats = ComputeStats(pair.flow, pair.valid, pair.occ, pair.hole);
  if (times) {
    times->render_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    times->inpaint_ms = MsSince(t1);
    times->mpi_ms = mpi_ms_;
  }
  return pair;
}

PairStats ComputeStats(const cv::Mat2f& flow, const cv::Mat1b& valid, const cv::Mat1b& occ, const cv::Mat1b& hole) {
  PairStats s;
  double sum = 0;
  long n = 0, n_occ = 0;
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x) {
      if (!valid(y, x)) continue;
      const double m = std::hypot(flow(y, x)[0], flow(y, x)[1]);
      sum += m;
      s.flow_max = std::max(s.flow_max, m);
      ++n;
      n_occ += occ(y, x) != 0;
    }
  s.flow_mean = n ? sum / n : 0;
  s.occluded_fraction = n ? static_cast<double>(n_occ) / n : 0;
  s.hole_fraction = static_cast<double>(cv::countNonZero(hole)) / hole.total();
  return s;
}

}  // namespace fa
