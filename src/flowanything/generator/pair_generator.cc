#include "flowanything/generator/pair_generator.h"

#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

#include "flowanything/mpi/rgbd_mpi.h"
#include "flowanything/render/composite.h"
#include "flowanything/render/crack_closing.h"
#include "flowanything/render/fill_mask.h"
#include "flowanything/render/frame_mask.h"
#include "flowanything/render/renderer.h"
#include "flowanything/scene/object_depth.h"
#include "flowanything/scene/object_proposals.h"
#include "flowanything/util/enum_names.h"
#include "flowanything/util/error.h"
#include "flowanything/util/format.h"

namespace fa {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// An object's own motion about its centroid c, followed by the camera's: X_t = Rc (Ro (X - c) + c + to) + tc.
Rigid3 SegmentMotion(const Rigid3& camera, const Rigid3& own, const cv::Vec3d& c) {
  return camera * Rigid3{own.R, c - own.R * c + own.t};
}

}  // namespace

MissingDepth ParseMissingDepth(const std::string& name) {
  return EnumFromName(kMissingDepthNames, name, "missing_depth", "value");
}

void ObjectOptions::AddExplicitOwn(const std::string& text, const std::string& field) {
  const size_t colon = text.find(':');
  const std::string key = text.substr(0, colon);
  int k = 0;
  const bool digits = !key.empty() && key.size() <= 6 && key.find_first_not_of("0123456789") == std::string::npos;
  if (digits) k = std::stoi(key);
  if (colon == std::string::npos || k < 1)
    throw OptionError(field, ": expected K:tx,ty,tz,ax,ay,az (K from 1), got '" + text + "'");
  if (explicit_own.count(k)) throw OptionError(field, ": object " + key + " is given twice ('" + text + "')");
  explicit_own[k] = ParseRigid3(text.substr(colon + 1), field);
}

namespace {

// `v` finite and in [lo, hi]; else OptionError(field, ": must be RANGE, got V").
void InRange(const char* field, double v, double lo, double hi, const char* range) {
  if (!(std::isfinite(v) && v >= lo && v <= hi)) throw OptionError(field, std::string(": must be ") + range + ", got " + FormatNumber(v));
}

}  // namespace

void GeneratorOptions::Check() const {
  InRange("planes", planes, 2, 1024, "in 2..1024");
  InRange("objects", objects.pick.max_objects, 0, 254, "in 0..254");
  InRange("min_object_area", objects.pick.min_area_fraction, 0, 1, "in 0..1 (a share of the image)");
  InRange("object_scale", objects.motion_scale, 0, 1e3, "finite, in 0..1000");
  if (!IsKnownEnum(kObjectOrderNames, objects.pick.order)) throw OptionError("object_order", ": not a known order");
  if (!objects.explicit_own.empty() && objects.pick.max_objects == 0)
    throw OptionError("object_motion", " needs moving objects (objects > 0)");
  for (const auto& [k, m] : objects.explicit_own)
    if (k < 1 || k > objects.pick.max_objects)
      throw OptionError("object_motion", " " + std::to_string(k) + ": only objects 1.." +
                                             std::to_string(objects.pick.max_objects) + " are asked for");
  if (!inpainter) throw OptionError("inpaint", ": no filler given");
  InRange("hole_coverage", hole_coverage, 1e-6, 1, "in (0, 1]");
  InRange("max_magnification", max_magnification, 1, 1e6, "at least 1");
  if (!IsKnownEnum(kMissingDepthNames, missing_depth)) throw OptionError("missing_depth", ": not a known policy");
  InRange("completion_radius", completion_radius, 0, 64, "in 0..64 px");
  InRange("close_gap", close_gap, 0, 1024, "in 0..1024 plane steps");
  InRange("crack_radius", crack_radius, 0, 8, "in 0..8 px");
  CrackClosingOptions{crack_radius, 0, 0.5f}.Check();
  budget.Check();
}

ImageScene::ImageScene(cv::Mat3b image, SceneDepth depth, const Intrinsics& intrinsics, const GeneratorOptions& options,
                       cv::Mat1i instances)
    : image_(std::move(image)), depth_(std::move(depth)), intrinsics_(intrinsics), options_(options),
      inpainter_(options.inpainter) {
  options_.Check();
  if (image_.size() != depth_.disparity.size()) throw Error("image and depth sizes differ");
  if (options_.missing_depth == MissingDepth::kComplete) depth_ = CompleteDepthByColour(image_, depth_, options_.completion_radius);
  cv::divide(1.0, depth_.disparity, source_depth_);
  if (options_.objects.pick.max_objects > 0) {
    ObjectProposalOptions po;
    po.wanted = options_.objects.pick.max_objects;
    po.min_area = std::max(1e-4, options_.objects.pick.min_area_fraction);
    po.max_area = std::max(po.max_area, 2 * po.min_area);
    instances_ = instances.empty() ? ProposeObjects(image_, depth_.disparity, depth_.p_min, depth_.p_max, po) : instances;
    if (instances_.size() != image_.size()) throw Error("instance mask and image sizes differ");
  }
  if (options_.objects.pick.order == ObjectOrder::kLargest) {
    const Segmentation s = Pick(0);
    for (const auto& [k, m] : options_.objects.explicit_own)
      if (k < 1 || k > s.count())
        throw OptionError("object_motion", " " + std::to_string(k) + ": there are " + std::to_string(s.count()) +
                    " chosen objects (numbered from 1)");
    segmented_ = std::make_shared<const Segmented>(Build(s));
  }
}

Segmentation ImageScene::Pick(uint64_t seed) const {
  if (options_.objects.pick.max_objects <= 0) {
    Segmentation s;
    s.labels = cv::Mat1b(image_.size(), uchar(0));
    return s;
  }
  return PickObjects(instances_, options_.objects.pick, seed);
}

ImageScene::Segmented ImageScene::Build(const Segmentation& s) const {
  const auto t0 = std::chrono::steady_clock::now();
  Segmented out;
  out.segmentation = s;
  // Pixels without a depth value are in no segment unless asked for: what they show is filled.
  const bool drop_unknown = options_.missing_depth != MissingDepth::kFarthest && !depth_.known.empty();
  const cv::Mat1b rendered = drop_unknown ? depth_.known : cv::Mat1b();  // empty: every pixel
  // What the MPIs are built from: the depth map, each object's rendered pixels within its slab.
  const bool bounded = s.count() > 0 && !options_.mpi_model;
  out.disparity = bounded ? BoundObjectDepths(depth_.disparity, s.labels, depth_.known, intrinsics_, !drop_unknown)
                          : depth_.disparity;
  if (bounded) {
    cv::divide(1.0, out.disparity, out.depth);
  } else {
    out.depth = source_depth_;
  }
  RgbdMpiOptions mo;
  mo.planes = options_.planes;
  mo.close_gap = options_.close_gap;  // no background completion: the filler fills disocclusions
  if (options_.mpi_model) {
    const Mpi full = options_.mpi_model->Build(
        image_, depth_, PlaneDepthsUniformInDisparity(options_.planes, depth_.p_min, depth_.p_max));
    if (full.width != image_.cols || full.height != image_.rows)
      throw Error("MPI model " + options_.mpi_model->Name() + ": planes are not the image's size");
    if (s.count() == 0) {
      out.mpis.push_back(full);
    } else {
      for (int k = 0; k <= s.count(); ++k) out.mpis.push_back(RestrictToSegment(full, s.labels == k));
    }
  } else {
    auto member = [&](int k) {
      if (s.count() == 0) return rendered;
      cv::Mat1b m = s.labels == k;
      if (!rendered.empty()) m &= rendered != 0;
      return m;
    };
    // What a moving object uncovers is filled like every other disocclusion.
    for (int k = 0; k <= s.count(); ++k)
      out.mpis.push_back(BuildRgbdMpi(image_, out.disparity, depth_.p_min, depth_.p_max, mo, member(k)));
  }
  out.centroids.assign(s.count() + 1, cv::Vec3d(0, 0, 0));
  std::vector<double> n(s.count() + 1, 0);
  const cv::Matx33d kinv = intrinsics_.KInv();
  if (s.count() > 0) {  // the objects' centroids, of their rendered pixels (the background's stays unused)
    const cv::Mat1b centroid_of = options_.mpi_model ? cv::Mat1b() : rendered;  // a network renders every pixel
    for (int y = 0; y < image_.rows; ++y)
      for (int x = 0; x < image_.cols; ++x) {
        const int k = s.labels(y, x);
        if (k == 0 || (!centroid_of.empty() && !centroid_of(y, x))) continue;
        out.centroids[k] += kinv * cv::Vec3d(x, y, 1) * static_cast<double>(out.depth(y, x));
        ++n[k];
      }
    for (int k = 1; k <= s.count(); ++k)
      if (n[k] > 0) out.centroids[k] /= n[k];
  }
  mpi_ms_ = MsSince(t0);
  return out;
}

std::shared_ptr<const ImageScene::Segmented> ImageScene::SegmentsFor(uint64_t seed) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (segmented_ && (options_.objects.pick.order == ObjectOrder::kLargest || segmented_seed_ == seed)) return segmented_;
  segmented_ = std::make_shared<const Segmented>(Build(Pick(seed)));
  segmented_seed_ = seed;
  return segmented_;
}

PairMotion ImageScene::MotionFor(uint64_t seed) const {
  PairMotion m;
  m.seed = seed;
  Rng rng(seed);
  const double scale = depth_.NearestDepth();
  m.camera = options_.motion ? *options_.motion : fa::SampleMotion(options_.ranges, scale, rng);
  const int count = options_.objects.pick.order == ObjectOrder::kRandom ? Pick(seed).count() : segmented_->segmentation.count();
  const MotionRanges object_ranges = options_.ranges.Scaled(options_.objects.motion_scale);
  for (const auto& [k, own] : options_.objects.explicit_own)
    if (k > count) throw OptionError("object_motion", " " + std::to_string(k) + ": only " + std::to_string(count) + " objects were chosen");
  for (int k = 1; k <= count; ++k) {
    const auto e = options_.objects.explicit_own.find(k);
    m.object_own.push_back(e != options_.objects.explicit_own.end() ? e->second : fa::SampleMotion(object_ranges, scale, rng));
  }
  return m;
}

Pair ImageScene::Render(const Rigid3& camera, StageTimes* times) const {
  PairMotion m;
  m.camera = camera;
  m.object_own.assign(SegmentsFor(0)->segmentation.count(), Rigid3::Identity());
  return Render(m, times);
}

Pair ImageScene::Render(const PairMotion& motion, StageTimes* times) const {
  const auto t0 = std::chrono::steady_clock::now();
  Pair pair = RenderUnfilled(motion);
  const auto t1 = std::chrono::steady_clock::now();
  FillIn(pair);
  pair.fill.fill_fraction = pair.stats.hole_fraction;
  if (times) {
    times->render_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    times->inpaint_ms = MsSince(t1);
    times->mpi_ms = mpi_ms_;
  }
  return pair;
}

ViewPair ImageScene::Views(const Rigid3& motion) const {
  return {intrinsics_, options_.second_intrinsics.value_or(intrinsics_), image_.cols, image_.rows, motion};
}

void ImageScene::FillIn(Pair& pair) const {
  cv::Mat1b objects;  // rendered pixels of moving objects: never a source for what they uncover
  if (!pair.img2_segments.empty()) objects = (pair.img2_segments > 0) & (pair.hole == 0);
  pair.img2 = inpainter_->FillRegions({pair.img2, pair.hole, pair.depth2, pair.outside, &objects, pair.segments.size() > 1});
  pair.filler = inpainter_->Name();
}

Pair ImageScene::Sample(uint64_t seed, StageTimes* times) const {
  const auto t0 = std::chrono::steady_clock::now();
  const FillBudget& b = options_.budget;
  PairMotion m = MotionFor(seed);
  // Every draw keeps the pair's objects: their MPIs are fetched once (with objects picked at random
  // per pair, pairs rendered at once would otherwise rebuild them for each other).
  const std::shared_ptr<const Segmented> segmented = SegmentsFor(m.seed);
  // Draws are judged by their target views alone; only the kept one is completed.
  Targets kept = RenderTargets(m, segmented);
  FillRecord rec;
  if (!options_.motion && b.max_fill < 1 && kept.hole_fraction > b.max_fill) {
    // Redraw from derived seeds (the objects stay those of the pair seed), keep the least filling.
    bool fits = false;
    for (int k = 1; k <= b.max_redraws && !fits; ++k) {
      PairMotion r = MotionFor(RedrawSeed(seed, k));
      r.seed = m.seed;
      Targets t = RenderTargets(r, segmented);
      rec.redraws = k;
      if (t.hole_fraction < kept.hole_fraction) kept = std::move(t);
      fits = kept.hole_fraction <= b.max_fill;
    }
    // Then scale the least filling draw down until it fits.
    const PairMotion best = kept.motion;
    for (int k = 1; k <= b.max_scale_steps && !fits; ++k) {
      const double s = std::pow(b.scale_step, k);
      PairMotion r = best;
      r.camera = ScaleMotion(best.camera, s);
      for (Rigid3& o : r.object_own) o = ScaleMotion(o, s);
      kept = RenderTargets(r, segmented);
      rec.motion_scale = s;
      fits = kept.hole_fraction <= b.max_fill;
    }
  }
  Pair pair = Complete(std::move(kept));
  const auto t1 = std::chrono::steady_clock::now();
  FillIn(pair);
  rec.fill_fraction = pair.stats.hole_fraction;
  pair.fill = rec;
  if (times) {
    times->render_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    times->inpaint_ms = MsSince(t1);
    times->mpi_ms = mpi_ms_;
  }
  return pair;
}

ImageScene::Targets ImageScene::RenderTargets(const PairMotion& motion, std::shared_ptr<const Segmented> segmented) const {
  Targets t;
  t.motion = motion;
  t.segmented = std::move(segmented);
  const Segmentation& s = t.segmented->segmentation;
  if (static_cast<int>(motion.object_own.size()) != s.count())
    throw Error("sample motion: " + std::to_string(motion.object_own.size()) + " object motions for " +
                std::to_string(s.count()) + " objects");
  std::vector<TargetView> targets;
  std::vector<Rigid3> motions;
  CrackClosingOptions cracks;
  cracks.radius = options_.crack_radius;
  cracks.max_disparity_gap = options_.close_gap * (depth_.p_max - depth_.p_min) / (options_.planes - 1);
  cracks.covered = options_.hole_coverage;
  for (int k = 0; k <= s.count(); ++k) {
    SegmentRecord r;
    r.label = k;
    if (k == 0) {
      r.motion = motion.camera;
      r.area = static_cast<int>(s.labels.total()) - [&] { int a = 0; for (const auto& o : s.objects) a += o.area; return a; }();
    } else {
      r.instance = s.objects[k - 1].instance;
      r.area = s.objects[k - 1].area;
      r.own = motion.object_own[k - 1];
      r.motion = SegmentMotion(motion.camera, r.own, t.segmented->centroids[k]);
    }
    const ViewPair views = Views(r.motion);
    targets.push_back(RenderTarget(t.segmented->mpis[k], views));
    motions.push_back(r.motion);
    if (!options_.mpi_model) CloseCracks(targets.back(), cracks);
    t.segments.push_back(r);
  }
  cv::Mat1b front;
  t.target = CompositeByDepth(targets, true, &front);
  FillMaskOptions fo;
  fo.min_coverage = options_.hole_coverage;
  fo.max_magnification = options_.max_magnification;
  fo.hidden_tolerance = 1.5 * (depth_.p_max - depth_.p_min) / (options_.planes - 1);
  const Intrinsics second = options_.second_intrinsics.value_or(intrinsics_);
  t.reasons = FillReasons({t.target, front, motions, intrinsics_, second, t.segmented->disparity}, fo);
  if (s.count() > 0) t.front = std::move(front);
  t.hole = FillMask(t.reasons);
  t.hole_fraction = static_cast<double>(cv::countNonZero(t.hole)) / t.hole.total();
  return t;
}

Pair ImageScene::Complete(Targets&& t) const {
  const Segmentation& s = t.segmented->segmentation;
  std::vector<SourceView> sources;
  for (int k = 0; k <= s.count(); ++k) {
    const ViewPair views = Views(t.segments[k].motion);
    sources.push_back(RenderSource(t.segmented->mpis[k], views));
  }
  const SourceView source = SelectByLabel(sources, s.labels);
  const TargetView& target = t.target;
  const double step = (depth_.p_max - depth_.p_min) / (options_.planes - 1);
  Pair pair;
  pair.motion = t.motion.camera;
  pair.labels = s.labels;
  pair.segments = std::move(t.segments);
  pair.img1 = image_;
  pair.flow = source.flow;
  pair.valid = source.valid;
  pair.occ = OcclusionMask(source, target, 1.5 * step, t.hole);
  pair.hole = t.hole;
  pair.fill_reasons = t.reasons;
  pair.img2_segments = t.front;
  pair.depth2 = target.depth;  // t is ours, and its depth is not read again: no copy
  pair.depth2.setTo(0, pair.hole);
  pair.depth1 = t.segmented->depth;
  pair.img2 = TargetImage(target);
  // Out of frame: what maps outside the source, and the uncovered pixels that would at the
  // farthest depth rendered near them.
  pair.outside = OutOfFrameFill(Views(t.motion.camera),
                                t.reasons == static_cast<uchar>(FillReason::kUncovered), pair.depth2, image_.cols,
                                image_.rows);
  pair.outside.setTo(1, t.reasons == static_cast<uchar>(FillReason::kOutOfFrame));
  pair.stats = ComputeStats(pair.flow, pair.valid, pair.occ, pair.hole);
  pair.objects_requested = options_.objects.pick.max_objects;
  return pair;
}

Pair ImageScene::RenderUnfilled(const PairMotion& motion) const {
  return Complete(RenderTargets(motion, SegmentsFor(motion.seed)));
}

}  // namespace fa
