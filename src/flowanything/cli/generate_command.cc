// `flowanything generate`: images with depth -> training pairs on disk.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>

#include "flowanything/cli/cli.h"
#include "flowanything/cli/commands.h"
#include "flowanything/cli/model_flags.h"
#include "flowanything/cli/option_parsing.h"
#include "flowanything/cli/stop_signal.h"
#include "flowanything/controllers/input_list.h"
#include "flowanything/generator/pair_generator.h"
#include "flowanything/controllers/runner.h"
#include "flowanything/dataset/sample_writer.h"
#include "flowanything/inpaint/inpainter.h"
#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"
#include "flowanything/util/progress.h"
#include "flowanything/util/rng.h"

namespace fa {
namespace {

struct GenerateArgs {
  std::string image, depth, images, depths, mask, masks, out;
  std::string photo;  // positional: the same as --image
  int objects = 0;
  double min_object_area = 0.005, object_scale = 0.5;
  std::string object_order = "largest";
  std::vector<std::string> object_motions;
  std::string depth_kind = "inverse";
  double depth_scale = 1.0;
  std::string intrinsics;
  double fov = kDefaultFovDeg;
  std::string motion;
  std::string preset = "driving";
  std::vector<std::string> ranges;
  int planes = 64;
  int pairs_per_image = 1;
  uint64_t seed = 0;
  std::string format = "flo", layout = "samples", inpaint = kDefaultInpainter;
  double max_fill = 0.4;
  double close_gap = 4.0;
  int crack_radius = 1;
  std::string missing_depth = "complete";
  bool save_depth = false, preview = false, quiet = false;
  int threads = 0, workers = 0;
  std::string list, shard;
  int shard_count = 0, shard_size = 1000;
  bool resume = false, overwrite = false;
  long max_failures = -1;
  double max_megapixels = 40;
  ModelSpec models;
};

// What only the command has: threads and the shard count from the environment.
void CheckCommandNumbers(const GenerateArgs& a) {
  if (a.shard_count < 0) throw OptionError("shard_count", ": must be >= 0, got " + std::to_string(a.shard_count));
  if (a.threads < 0 || a.threads > 4096)
    throw OptionError("threads", ": must be in 0..4096 (0: all cores), got " + std::to_string(a.threads));
}

GeneratorOptions OptionsFor(const GenerateArgs& a) {
  GeneratorOptions o;
  o.planes = a.planes;
  o.ranges = MotionRanges::Preset(a.preset);
  for (const std::string& r : a.ranges) {
    const size_t colon = r.find(':');
    if (colon == std::string::npos) throw Error("--range: expected NAME:LO,HI, got '" + r + "'");
    const std::vector<double> v = ParseNumberList(r.substr(colon + 1), "--range");
    if (v.size() == 2 && (!std::isfinite(v[0]) || !std::isfinite(v[1]) || v[0] > v[1]))
      throw Error("--range: LO and HI must be finite with LO <= HI, got '" + r + "'");
    if (v.size() != 2) throw Error("--range: expected NAME:LO,HI, got '" + r + "'");
    o.ranges.Override(r.substr(0, colon), v[0], v[1]);
  }
  if (!a.motion.empty()) o.motion = ParseRigidMotion(a.motion, "--motion");
  o.objects.pick.max_objects = a.objects;
  o.objects.pick.min_area_fraction = a.min_object_area;
  if (a.object_order != "largest" && a.object_order != "random")
    throw Error("--object-order: '" + a.object_order + "' (largest, random)");
  o.objects.pick.random_order = a.object_order == "random";
  o.objects.motion_scale = a.object_scale;
  for (const std::string& m : a.object_motions) {
    const size_t colon = m.find(':');
    int k = 0;
    try {
      k = std::stoi(m.substr(0, colon));
    } catch (const std::logic_error&) {
    }
    if (colon == std::string::npos || k < 1) throw Error("--object-motion: expected K:tx,ty,tz,ax,ay,az (K from 1), got '" + m + "'");
    o.objects.explicit_own[k] = ParseRigidMotion(m.substr(colon + 1), "--object-motion");
  }
  o.inpainter = MakeInpainter(a.inpaint);  // an unknown name or bad parameter fails here
  o.budget.max_fill = a.max_fill;
  o.close_gap = a.close_gap;
  o.crack_radius = a.crack_radius;
  o.missing_depth = ParseMissingDepth(a.missing_depth);
  o.Check();  // every generator field, before any model loads
  return o;
}

SceneInputs InputsFor(const GenerateArgs& a) {
  SceneInputs in;
  in.depth_kind = ParseDepthKind(a.depth_kind);
  in.depth_scale = a.depth_scale;
  if (!a.intrinsics.empty()) in.intrinsics = ParseIntrinsicsText(a.intrinsics, "--intrinsics");
  in.fov_deg = a.fov;
  in.max_megapixels = a.max_megapixels;
  in.Check();
  return in;
}

LoadedScene Load(const InputItem& item, const SceneInputs& in, const GeneratorOptions& o, const ModelSet& models,
                 bool quiet) {
  if (item.depth_missing) throw FileError(item.image, "no depth file with its stem in the --depths folder");
  LoadedScene s = LoadScene({item.image, item.depth, item.mask, item.stem}, in, o, models);
  if (!quiet)
    for (const std::string& note : s.notes) std::cerr << "flowanything: note: " << note << "\n";
  return s;
}

RunOptions RunOptionsFor(const GenerateArgs& a) {
  RunOptions ro;
  ro.writer = {ParseFlowFormat(a.format), ParseLayout(a.layout), a.save_depth, a.preview};
  ro.workers = a.workers;
  ro.pairs_per_image = a.pairs_per_image;
  ro.seed = a.seed;
  ro.resume = a.resume;
  ro.overwrite = a.overwrite;
  ro.max_failures = a.max_failures;
  ro.tar_shard_size = a.shard_size;
  ro.shard = a.shard.empty() ? Shard::FromEnvironment(a.shard_count) : Shard::Parse(a.shard);
  ro.Check();
  return ro;
}

int RunGenerate(const GenerateArgs& a) {
  CheckCommandNumbers(a);
  const SceneInputs inputs = InputsFor(a);  // --intrinsics and --depth-kind checked now, not per photo
  SetNumThreads(a.threads);
  // Every option is checked before any model loads or anything is written.
  const RunOptions ro = RunOptionsFor(a);
  GeneratorOptions options = OptionsFor(a);
  const ModelSet models = LoadModels(a.models, NumThreads());
  if (models.inpainter) options.inpainter = models.inpainter;
  options.mpi_model = models.mpi;

  if (!a.quiet && models.depth_is_prior && a.depth.empty() && a.depths.empty() &&
      (!a.image.empty() || !a.images.empty() || !a.list.empty()))
    std::cerr << "flowanything: note: no depth file or --depth-model: using the weight-free geometric depth prior; "
                 "real datasets should use a depth model (docs/models.md)\n";
  std::vector<InputItem> items;
  // One photo (or the demo scene) is loaded and checked before anything is written: its errors
  // are the command's. Folder and list runs record failing inputs and go on.
  std::optional<LoadedScene> first;
  if (!a.image.empty() || !a.depth.empty()) {
    if (a.image.empty()) throw Error("--depth needs --image");
    items.push_back({a.image, a.depth, a.mask, SampleStem(a.image)});
    first = Load(items[0], inputs, options, models, a.quiet);
  } else if (!a.images.empty() || !a.list.empty()) {
    if (!a.images.empty() && !a.list.empty()) throw Error("--images and --list: give one of them");
    items = a.list.empty() ? ListInputs(a.images, a.depths, a.masks) : ListInputsFromFile(a.list, a.depths, a.masks);
  } else {
    if (!a.quiet) std::cerr << "flowanything: no --image given: using the built-in RGB-D demo scene (640x480)\n";
    items.push_back({"builtin:demo", "builtin:demo", "", "demo"});
    first = LoadDemoScene(options);
  }
  std::mutex model_mutex;  // the model providers serve one call at a time
  const SceneLoader loader = [&](const InputItem& item) -> LoadedScene {
    if (first && item.image == first->image_path) {
      LoadedScene s = std::move(*first);
      first.reset();
      return s;
    }
    std::lock_guard<std::mutex> lock(model_mutex);
    return Load(item, inputs, options, models, a.quiet);
  };
  InstallStopHandlers();
  std::unique_ptr<ProgressBar> progress;
  RunHooks hooks;
  hooks.stop_requested = StopRequested;
  hooks.on_start = [&](long total) { progress = std::make_unique<ProgressBar>(total, "pairs", a.quiet); };
  hooks.on_sample = [&] { progress->Add(); };
  hooks.on_failure = [&](const std::string& stage, const std::string& message) {
    if (!a.quiet) std::cerr << "\nflowanything: failed (" << stage << "): " << SpellFields(message, FlagForField) << "\n";
  };
  const RunSummary r = RunDataset(items, loader, ro, a.out, hooks);
  if (progress) progress->Finish();
  if (!a.quiet) {
    const double busy = r.load_ms + r.render_ms + r.write_ms;
    std::fprintf(stderr, "flowanything: %ld written, %ld skipped (already done), %ld failed; %.2f pairs/s in %.1f s",
                 r.written, r.skipped, r.failed, r.PairsPerSecond(), r.seconds);
    if (busy > 0)
      std::fprintf(stderr, " (load %.0f%%, render %.0f%%, write %.0f%%)", 100 * r.load_ms / busy,
                   100 * r.render_ms / busy, 100 * r.write_ms / busy);
    std::fprintf(stderr, "\nflowanything: manifest: %s/%s\n", a.out.c_str(), ManifestName(ro.shard).c_str());
    if (r.failed) std::fprintf(stderr, "flowanything: failures: %s/%s\n", a.out.c_str(), FailuresName(ro.shard).c_str());
    if (r.short_of_objects)
      std::fprintf(stderr,
                   "flowanything: note: %ld of %ld samples have fewer moving objects than --objects %d (the manifest "
                   "records objects_requested and objects_placed)\n",
                   r.short_of_objects, r.written, a.objects);
    if (r.fill_adjusted)
      std::fprintf(stderr, "flowanything: note: %ld samples had their motion redrawn or scaled to fill at most %.2f of img2 (--max-fill)\n",
                   r.fill_adjusted, a.max_fill);
  }
  if (a.quiet && r.failed)  // -q hides progress, never errors
    std::fprintf(stderr, "flowanything: error: %ld input(s) failed: %s/%s\n", r.failed, a.out.c_str(),
                 FailuresName(ro.shard).c_str());
  if (r.interrupted) {
    std::fprintf(stderr, "flowanything: interrupted; the dataset is consistent: rerun with --resume to finish it\n");
    return 130;
  }
  if (r.aborted) {
    std::fprintf(stderr, "flowanything: stopped: more than %ld inputs failed (--max-failures)\n", a.max_failures);
    return 1;
  }
  return r.failed > 0 ? 1 : 0;
}

}  // namespace

std::function<int()> AddGenerateCommand(CLI::App& app) {
  auto args = std::make_shared<GenerateArgs>();
  GenerateArgs& a = *args;
  CLI::App* c = app.add_subcommand("generate", "Make training pairs (img1, img2, flow, valid, occ) from images with depth.\n"
                                               "With no input flags, uses a built-in RGB-D demo scene.");
  c->add_option("photo", a.photo, "One input photo (the same as --image)");
  c->add_option("--image", a.image, "One input photo (without --depth: depth from --depth-model or the geometric prior)");
  c->add_option("--depth", a.depth, "Its depth map (PNG 8/16-bit, PFM, float TIFF/EXR)");
  c->add_option("--images", a.images, "A folder of photos");
  c->add_option("--depths", a.depths, "A folder of depth maps, matched to the photos by file stem");
  c->add_option("--depth-kind", a.depth_kind, "What the depth file holds: depth | disparity | inverse (relative inverse depth, as monocular networks output)")
      ->capture_default_str();
  c->add_option("--depth-scale", a.depth_scale, "File value times S = metric depth or disparity")->capture_default_str();
  c->add_option("--intrinsics", a.intrinsics, "fx,fy,cx,cy in pixels (default: from --fov, centred)");
  c->add_option("--fov", a.fov, "Horizontal field of view in degrees when no --intrinsics")->capture_default_str();
  c->add_option("--motion", a.motion, "Explicit motion X_t = R X_s + t: tx,ty,tz,ax,ay,az (radians, R = Rz Ry Rx) or 12 numbers (R row-major, t)");
  c->add_option("--preset", a.preset, "Motion preset: driving | general")->capture_default_str();
  c->add_option("--range", a.ranges, "Override one preset range: NAME:LO,HI with NAME in tx ty tz ax ay az (repeatable)");
  c->add_option("--mask", a.mask, "Instance mask for --image (PNG: 0 = background, k = instance k; binary = one object)");
  c->add_option("--masks", a.masks, "A folder of instance masks, matched to the photos by file stem");
  c->add_option("--objects", a.objects, "Moving objects per pair (0 = camera motion only); without masks they are proposed from depth")
      ->capture_default_str();
  c->add_option("--min-object-area", a.min_object_area, "Smallest object as a share of the image")->capture_default_str();
  c->add_option("--object-order", a.object_order, "Which objects: largest | random (by the pair seed)")->capture_default_str();
  c->add_option("--object-scale", a.object_scale, "Object motion ranges = camera preset ranges times this")->capture_default_str();
  c->add_option("--object-motion", a.object_motions,
                "Own motion of chosen object K (from 1): K:tx,ty,tz,ax,ay,az or K: and 12 numbers; rotation about the object's centroid (repeatable)");
  c->add_option("--planes", a.planes, "MPI planes")->capture_default_str();
  c->add_option("--pairs-per-image", a.pairs_per_image, "Pairs made from each image")->capture_default_str();
  c->add_option("--seed", a.seed, "Run seed; each pair's seed derives from it, the image stem and the pair index")->capture_default_str();
  c->add_option("--format", a.format, "Flow file: flo | kitti | both")->capture_default_str();
  c->add_option("--layout", a.layout, "samples (one folder per sample) | flat (image_1/ image_2/ flow/ ...) | webdataset (.tar shards)")->capture_default_str();
  c->add_option("--inpaint", a.inpaint,
                "Filler of every pixel the fill mask (hole.png) marks: smooth (the nearest rendered colour, blurred over the "
                "fill; moving objects are never sources) | layered (far-side Telea for disocclusions, NS blended into a smooth fill out of frame; slow) | pullpush "
                "| telea | ns | depth | fsr-fast; smooth:KEY=V;... and layered:KEY=V;... tune them (docs/method.md)")
      ->capture_default_str();
  c->add_option("--close-gap", a.close_gap,
                "No cracks: neighbours at most this many plane steps apart are one surface, closed by walls across the planes "
                "and by closing the rendered view (0 = off)")
      ->capture_default_str();
  c->add_option("--crack-radius", a.crack_radius, "Widest crack closed in the rendered view is 2R px (0 = off)")->capture_default_str();
  c->add_option("--missing-depth", a.missing_depth,
                "Pixels of a depth file without a value (0, 65535 in 16-bit depth, NaN, inf): complete (up to 2 px from a "
                "value: the depth of the neighbour of the nearest colour; farther: as fill) | fill (not rendered: what they "
                "show in img2 is filled and marked, their flow invalid) | farthest (rendered at the farthest valid "
                "neighbour's depth)")
      ->capture_default_str();
  c->add_option("--max-fill", a.max_fill,
                "Fill budget: a sampled motion filling more than this share of img2 is redrawn (4 times) from the seed, then "
                "scaled down until it fits (>= 1: off)")
      ->capture_default_str();
  c->add_flag("--save-depth", a.save_depth, "Also write depth1.pfm and depth2.pfm");
  c->add_flag("--preview", a.preview, "Also write preview.png: img1 | img2 over flow colour | masks (occ red, hole blue)");
  c->add_option("--threads", a.threads, "Threads in all (0 = all cores)")->capture_default_str();
  c->add_option("--workers", a.workers, "Pairs made at once (0 = one per thread), from one photo or several; the threads are shared among them")
      ->capture_default_str();
  c->add_option("--list", a.list, "A text file of photo paths, one per line (instead of --images)");
  c->add_flag("--resume", a.resume, "Continue an interrupted run in --out: remove unfinished samples, skip finished ones");
  c->add_flag("--overwrite", a.overwrite, "Start again over an existing dataset in --out");
  c->add_option("--max-failures", a.max_failures, "Stop once more inputs than this have failed (-1 = never)")
      ->capture_default_str();
  c->add_option("--shard", a.shard, "Process shard i of n (i/n); default from SLURM_ARRAY_TASK_ID/COUNT or JOB_COMPLETION_INDEX");
  c->add_option("--shard-count", a.shard_count, "Number of shards when taken from JOB_COMPLETION_INDEX (Kubernetes)");
  c->add_option("--shard-size", a.shard_size, "Samples per .tar with --layout webdataset")->capture_default_str();
  c->add_option("--max-megapixels", a.max_megapixels,
                "Largest photo processed, in megapixels (checked from the header before decoding; 0: no limit)")
      ->capture_default_str();
  c->add_flag("--quiet,-q", a.quiet, "No progress lines (errors are still printed)");
  c->add_option("--out", a.out, "Output folder")->required();
  AddModelFlags(c, &a.models);
  return [args] {
    if (!args->photo.empty()) {
      if (!args->image.empty()) throw Error("give the photo either as a positional argument or with --image");
      args->image = args->photo;
    }
    return RunGenerate(*args);
  };
}

}  // namespace fa
