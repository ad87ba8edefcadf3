// Google Benchmark of the hot stages on the built-in scene at 640x480, 64 planes:
// MPI build, target rendering, source (flow) rendering, occlusion, pull-push fill, PNG coding. `flowanything bench` gives the per-pair
// stage table; this binary isolates each stage. BM_TrainingLoad: the trainer's loader on a
// generated dataset named by FLOWANYTHING_BENCH_DATA (skipped without it), for comparison with
// the Python reader (docs/pytorch.md).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "flowanything/dataset/sample.h"
#include "flowanything/depth/scene_depth.h"
#include "flowanything/inpaint/inpainter.h"
#include "flowanything/io/image_codec.h"
#include "flowanything/mpi/rgbd_mpi.h"
#include "flowanything/render/fill_mask.h"
#include "flowanything/render/renderer.h"
#include "flowanything/scene/demo_scene.h"
#include "flowanything/scene/object_depth.h"
#include "flowanything/train/training_data.h"
#include "flowanything/util/parallel.h"

namespace {

struct Fixture {
  fa::DemoScene demo = fa::MakeDemoScene(640, 480);
  fa::SceneDepth depth = fa::MakeSceneDepth(demo.depth, fa::DepthKind::kDepth, 1.0, "demo");
  fa::Rigid3 motion = fa::Rigid3::FromEuler(0.3, -0.1, 0.6, 0.01, -0.02, 0.01);
  int band = fa::BackgroundBandFor(demo.intrinsics.fx, 0.7, depth.p_min, depth.p_max, 640, 480);
};
const Fixture& F() {
  static Fixture f;
  return f;
}

// The generator's MPI: no background completion, crack walls over 4 plane steps.
void BM_BuildMpi(benchmark::State& state) {
  fa::SetNumThreads(static_cast<int>(state.range(0)));
  fa::RgbdMpiOptions o;
  o.close_gap = 4;
  for (auto _ : state) benchmark::DoNotOptimize(fa::BuildRgbdMpi(F().demo.image, F().depth.disparity, F().depth.p_min, F().depth.p_max, o));
}
// With the background completion of the former default.
void BM_BuildMpiWithBackground(benchmark::State& state) {
  fa::SetNumThreads(static_cast<int>(state.range(0)));
  fa::RgbdMpiOptions o;
  o.background_band = F().band;
  for (auto _ : state) benchmark::DoNotOptimize(fa::BuildRgbdMpi(F().demo.image, F().depth.disparity, F().depth.p_min, F().depth.p_max, o));
}
void BM_RenderTarget(benchmark::State& state) {
  fa::SetNumThreads(static_cast<int>(state.range(0)));
  fa::RgbdMpiOptions o;
  o.background_band = F().band;
  const fa::Mpi mpi = fa::BuildRgbdMpi(F().demo.image, F().depth.disparity, F().depth.p_min, F().depth.p_max, o);
  const auto views = fa::ViewPair::Same(F().demo.intrinsics, 640, 480, F().motion);
  for (auto _ : state) benchmark::DoNotOptimize(fa::RenderTarget(mpi, views));
}
void BM_RenderSource(benchmark::State& state) {
  fa::SetNumThreads(static_cast<int>(state.range(0)));
  fa::RgbdMpiOptions o;
  o.background_band = F().band;
  const fa::Mpi mpi = fa::BuildRgbdMpi(F().demo.image, F().depth.disparity, F().depth.p_min, F().depth.p_max, o);
  const auto views = fa::ViewPair::Same(F().demo.intrinsics, 640, 480, F().motion);
  for (auto _ : state) benchmark::DoNotOptimize(fa::RenderSource(mpi, views));
}

// The per-pair stages after the target view: occlusion from both views, the pull-push fill of the
// view's holes, and PNG encoding and decoding of the filled view.
struct PairFixture {
  fa::Mpi mpi;
  fa::TargetView target;
  fa::SourceView source;
  cv::Mat3b view;
  cv::Mat1b hole;
  std::vector<unsigned char> png;
  PairFixture() {
    fa::RgbdMpiOptions o;
    o.close_gap = 4;
    mpi = fa::BuildRgbdMpi(F().demo.image, F().depth.disparity, F().depth.p_min, F().depth.p_max, o);
    const auto views = fa::ViewPair::Same(F().demo.intrinsics, 640, 480, F().motion);
    target = fa::RenderTarget(mpi, views);
    source = fa::RenderSource(mpi, views);
    view = fa::TargetImage(target);
    hole = target.coverage < 0.5f;
    view = fa::PullPushFill(view, hole == 0);
    png = fa::EncodePngBytes(view);
  }
};
const PairFixture& P() {
  static PairFixture p;
  return p;
}
void BM_OcclusionMask(benchmark::State& state) {
  fa::SetNumThreads(1);
  for (auto _ : state) benchmark::DoNotOptimize(fa::OcclusionMask(P().source, P().target, 0.01));
}
void BM_PullPushFill(benchmark::State& state) {
  fa::SetNumThreads(1);
  const cv::Mat3b unfilled = fa::TargetImage(P().target);
  for (auto _ : state) benchmark::DoNotOptimize(fa::PullPushFill(unfilled, P().hole == 0));
}
// The fill mask of the pair's view (render/fill_mask.h), and the default filler over it.
// Arg: grow thin parts (1, the generator's setting) or not (0).
void BM_FillReasons(benchmark::State& state) {
  fa::SetNumThreads(1);
  fa::FillMaskOptions o;
  o.hidden_tolerance = 1.5 * (F().depth.p_max - F().depth.p_min) / 63;
  o.grow_thin = state.range(0) != 0;
  const std::vector<fa::Rigid3> motions = {F().motion};
  const cv::Mat1b front;
  for (auto _ : state)
    benchmark::DoNotOptimize(fa::FillReasons({P().target, front, motions, F().demo.intrinsics, F().demo.intrinsics, F().depth.disparity}, o));
}
void BM_Stretched(benchmark::State& state) {
  fa::SetNumThreads(1);
  cv::Mat2f xs(480, 640);
  for (int y = 0; y < 480; ++y) for (int x = 0; x < 640; ++x) xs(y, x) = cv::Vec2f(x * 0.9f, y * 1.1f);
  for (auto _ : state) benchmark::DoNotOptimize(fa::StretchedPixels(xs, cv::Mat1b(), 2.0));
}
void BM_SmoothFill(benchmark::State& state) {
  fa::SetNumThreads(1);
  const cv::Mat3b unfilled = fa::TargetImage(P().target);
  cv::Mat1f depth = P().target.depth.clone();
  depth.setTo(0, P().hole);
  const cv::Mat1b none;
  for (auto _ : state) benchmark::DoNotOptimize(fa::SmoothFill({unfilled, P().hole, depth, none}, fa::SmoothFillOptions{}));
}
// Two objects' depths held to their slabs and interiors (once per photo with --objects): a disc of
// radius 120 px, as large as the flower of flower.jpg (e = 30 px), and a 100 x 60 px box.
void BM_BoundObjectDepths(benchmark::State& state) {
  cv::Mat1b labels(480, 640, uchar(0));
  cv::circle(labels, {320, 240}, 120, 1, cv::FILLED);
  labels(cv::Rect(480, 40, 100, 60)).setTo(2);
  for (auto _ : state)
    benchmark::DoNotOptimize(fa::BoundObjectDepths(F().depth.disparity, labels, {}, F().demo.intrinsics));
}
// The photo's depth to disparity (per photo), and the pair's flow statistics (per pair).
void BM_MakeSceneDepth(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(fa::MakeSceneDepth(F().demo.depth, fa::DepthKind::kDepth, 1.0, "demo"));
}
void BM_ComputeStats(benchmark::State& state) {
  const cv::Mat1b occ = fa::OcclusionMask(P().source, P().target, 0.01);
  for (auto _ : state) benchmark::DoNotOptimize(fa::ComputeStats(P().source.flow, P().source.valid, occ, P().hole));
}
void BM_EncodePng(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(fa::EncodePngBytes(P().view));
}
void BM_DecodePng(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(fa::DecodeImage(P().png, "view.png"));
}

}  // namespace

// One training sample of $FLOWANYTHING_BENCH_DATA (a dataset of ours, any layout) on this
// thread: Load(k) = read img1, img2, flow, valid + augmentation, as each loader worker does.
// Arg 0: no augmentation, centre crop the size of the samples (reading alone, what the Python
// reader's read(i) does); arg 1: the default augmentation at the 368x496 crop.
void BM_TrainingLoad(benchmark::State& state) {
  const char* root = std::getenv("FLOWANYTHING_BENCH_DATA");
  if (!root || !*root) {
    state.SkipWithError("set FLOWANYTHING_BENCH_DATA to a generated dataset");
    return;
  }
  fa::SetNumThreads(1);
  fa::train::TrainingDataOptions o;
  o.spec = std::string("fa:") + root;
  o.augment = state.range(0) != 0;
  std::vector<std::string> skipped;
  if (!o.augment) {  // the crop = the first sample's size: nothing cut
    const fa::train::TrainSample s = fa::train::TrainingData(o).Load(0, &skipped);
    o.crop_h = s.img1.rows;
    o.crop_w = s.img1.cols;
  }
  const fa::train::TrainingData data(o);
  int64_t k = 0;
  for (auto _ : state) benchmark::DoNotOptimize(data.Load(k++ % data.size(), &skipped));
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK(BM_BuildMpi)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BuildMpiWithBackground)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderTarget)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderSource)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_OcclusionMask)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PullPushFill)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FillReasons)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Stretched)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SmoothFill)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BoundObjectDepths)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MakeSceneDepth)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ComputeStats)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EncodePng)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DecodePng)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TrainingLoad)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
int main(int argc, char** argv) {
  fa::ConfigureAllocatorForThroughput();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
