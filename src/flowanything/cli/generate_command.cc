// `flowanything generate`: images with depth -> training pairs on disk. The flags bind straight
// onto the library's options structs (SceneInputs, GeneratorOptions, RunOptions and its
// WriterOptions, ModelSpec), whose Check() functions do the checking.
#include <cstdio>
#include <iostream>
#include <memory>
#include <mutex>
#include <optional>

#include "flowanything/cli/cli.h"
#include "flowanything/cli/commands.h"
#include "flowanything/cli/model_flags.h"
#include "flowanything/cli/option_parsing.h"
#include "flowanything/cli/stop_signal.h"
#include "flowanything/controllers/input_list.h"
#include "flowanything/controllers/runner.h"
#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"
#include "flowanything/util/progress.h"

namespace fa {
namespace {

struct GenerateArgs {
  SceneInputs inputs;
  GeneratorFlags generator;
  RunOptions run;
  ModelSpec models;
  std::string photo, image, depth, images, depths, list, mask, masks, out;  // the inputs ("" = none)
  std::string intrinsics, shard;  // option text: fx,fy,cx,cy; i/n
  int threads = 0, shard_count = 0;
  bool quiet = false;

  // The option texts into the structs, every field checked, before any model loads.
  GeneratorOptions Resolve() {
    if (shard_count < 0) throw OptionError("shard_count", ": must be >= 0, got " + std::to_string(shard_count));
    if (threads < 0 || threads > 4096)
      throw OptionError("threads", ": must be in 0..4096 (0: all cores), got " + std::to_string(threads));
    if (!intrinsics.empty()) inputs.intrinsics = ParseIntrinsics(intrinsics, "intrinsics");
    inputs.Check();
    run.shard = shard.empty() ? Shard::FromEnvironment(shard_count) : Shard::Parse(shard);
    run.Check();
    return generator.Resolve();
  }
};

void PrintSummary(const GenerateArgs& a, const GeneratorOptions& o, const RunSummary& r) {
  const double busy = r.load_ms + r.render_ms + r.write_ms;
  std::fprintf(stderr, "flowanything: %ld written, %ld skipped (already done), %ld failed; %.2f pairs/s in %.1f s", r.written,
               r.skipped, r.failed, r.PairsPerSecond(), r.seconds);
  if (busy > 0)
    std::fprintf(stderr, " (load %.0f%%, render %.0f%%, write %.0f%%)", 100 * r.load_ms / busy, 100 * r.render_ms / busy,
                 100 * r.write_ms / busy);
  std::fprintf(stderr, "\nflowanything: manifest: %s/%s\n", a.out.c_str(), ManifestName(a.run.shard).c_str());
  if (r.failed) std::fprintf(stderr, "flowanything: failures: %s/%s\n", a.out.c_str(), FailuresName(a.run.shard).c_str());
  if (r.short_of_objects)
    std::fprintf(stderr,
                 "flowanything: note: %ld of %ld samples have fewer moving objects than --objects %d (the manifest "
                 "records objects_requested and objects_placed)\n",
                 r.short_of_objects, r.written, o.objects.pick.max_objects);
  if (r.fill_adjusted)
    std::fprintf(stderr, "flowanything: note: %ld samples had their motion redrawn or scaled to fill at most %.2f of img2 (--max-fill)\n",
                 r.fill_adjusted, o.budget.max_fill);
}

int RunGenerate(GenerateArgs& a) {
  GeneratorOptions options = a.Resolve();  // every option is checked before any model loads or anything is written
  SetNumThreads(a.threads);
  const ModelSet models = LoadModels(a.models, NumThreads());
  if (models.inpainter) options.inpainter = models.inpainter;
  options.mpi_model = models.mpi;
  if (!a.quiet && models.depth_is_prior && a.depth.empty() && a.depths.empty() &&
      (!a.image.empty() || !a.images.empty() || !a.list.empty()))
    std::cerr << "flowanything: note: no depth file or --depth-model: using the weight-free geometric depth prior; "
                 "real datasets should use a depth model (docs/models.md)\n";
  auto load = [&](const InputItem& item) {
    if (item.depth_missing) throw FileError(item.image, "no depth file with its stem in the --depths folder");
    LoadedScene s = LoadScene({item.image, item.depth, item.mask, item.stem}, a.inputs, options, models);
    for (const std::string& note : s.notes)
      if (!a.quiet) std::cerr << "flowanything: note: " << note << "\n";
    return s;
  };
  // One photo (or the demo scene) is loaded and checked before anything is written: its errors
  // are the command's. Folder and list runs record failing inputs and go on.
  std::vector<InputItem> items;
  std::optional<LoadedScene> first;
  if (!a.image.empty() || !a.depth.empty()) {
    if (a.image.empty()) throw Error("--depth needs --image");
    items.push_back({a.image, a.depth, a.mask, SampleStem(a.image)});
    first = load(items[0]);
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
    return load(item);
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
  const RunSummary r = RunDataset(items, loader, a.run, a.out, hooks);
  if (progress) progress->Finish();
  if (!a.quiet) PrintSummary(a, options, r);
  if (a.quiet && r.failed)  // -q hides progress, never errors
    std::fprintf(stderr, "flowanything: error: %ld input(s) failed: %s/%s\n", r.failed, a.out.c_str(),
                 FailuresName(a.run.shard).c_str());
  if (r.interrupted) {
    std::fprintf(stderr, "flowanything: interrupted; the dataset is consistent: rerun with --resume to finish it\n");
    return 130;
  }
  if (r.aborted) {
    std::fprintf(stderr, "flowanything: stopped: more than %ld inputs failed (--max-failures)\n", a.run.max_failures);
    return 1;
  }
  return r.failed > 0 ? 1 : 0;
}

}  // namespace

std::function<int()> AddGenerateCommand(CLI::App& app) {
  auto args = std::make_shared<GenerateArgs>();
  GenerateArgs& a = *args;
  SceneInputs& in = a.inputs;
  GeneratorFlags& g = a.generator;
  ObjectOptions& obj = g.options.objects;
  RunOptions& run = a.run;
  CLI::App* c = app.add_subcommand("generate", "Make training pairs (img1, img2, flow, valid, occ) from images with depth.\n"
                                               "With no input flags, uses a built-in RGB-D demo scene.");
  c->add_option("photo", a.photo, "One input photo (the same as --image)");
  c->add_option("--image", a.image, "One input photo (without --depth: depth from --depth-model or the geometric prior)");
  c->add_option("--depth", a.depth, "Its depth map (PNG 8/16-bit, PFM, float TIFF/EXR)");
  c->add_option("--images", a.images, "A folder of photos");
  c->add_option("--depths", a.depths, "A folder of depth maps, matched to the photos by file stem");
  AddEnumOption(c, "--depth-kind", &in.depth_kind, kDepthKindNames,
                "What the depth file holds: depth | disparity | inverse (relative inverse depth, as monocular networks output)", "kind");
  c->add_option("--depth-scale", in.depth_scale, "File value times S = metric depth or disparity")->capture_default_str();
  c->add_option("--intrinsics", a.intrinsics, "fx,fy,cx,cy in pixels (default: from --fov, centred)");
  c->add_option("--fov", in.fov_deg, "Horizontal field of view in degrees when no --intrinsics")->capture_default_str();
  c->add_option("--motion", g.motion, "Explicit motion X_t = R X_s + t: tx,ty,tz,ax,ay,az (radians, R = Rz Ry Rx) or 12 numbers (R row-major, t)");
  AddEnumOption(c, "--preset", &g.preset, kMotionPresetNames, "Motion preset: driving | general", "preset");
  c->add_option("--range", g.ranges, "Override one preset range: NAME:LO,HI with NAME in tx ty tz ax ay az (repeatable)");
  c->add_option("--mask", a.mask, "Instance mask for --image (PNG: 0 = background, k = instance k; binary = one object)");
  c->add_option("--masks", a.masks, "A folder of instance masks, matched to the photos by file stem");
  c->add_option("--objects", obj.pick.max_objects, "Moving objects per pair (0 = camera motion only); without masks they are proposed from depth")
      ->capture_default_str();
  c->add_option("--min-object-area", obj.pick.min_area_fraction, "Smallest object as a share of the image")->capture_default_str();
  AddEnumOption(c, "--object-order", &obj.pick.order, kObjectOrderNames, "Which objects: largest | random (by the pair seed)", "order");
  c->add_option("--object-scale", obj.motion_scale, "Object motion ranges = camera preset ranges times this")->capture_default_str();
  c->add_option("--object-motion", g.object_motions,
                "Own motion of chosen object K (from 1): K:tx,ty,tz,ax,ay,az or K: and 12 numbers; rotation about the object's centroid (repeatable)");
  c->add_option("--planes", g.options.planes, "MPI planes")->capture_default_str();
  c->add_option("--pairs-per-image", run.pairs_per_image, "Pairs made from each image")->capture_default_str();
  c->add_option("--seed", run.seed, "Run seed; each pair's seed derives from it, the image stem and the pair index")->capture_default_str();
  AddEnumOption(c, "--format", &run.writer.format, kFlowFormatNames, "Flow file: flo | kitti | both", "format");
  AddEnumOption(c, "--layout", &run.writer.layout, kLayoutNames,
                "samples (one folder per sample) | flat (image_1/ image_2/ flow/ ...) | webdataset (.tar shards)", "layout");
  c->add_option("--inpaint", g.inpaint,
                "Filler of every pixel the fill mask (hole.png) marks: smooth (the nearest rendered colour, blurred over the "
                "fill; moving objects are never sources) | layered (far-side Telea for disocclusions, NS blended into a smooth fill out of frame; slow) | pullpush "
                "| telea | ns | depth | fsr-fast; smooth:KEY=V;... and layered:KEY=V;... tune them (docs/method.md)")
      ->capture_default_str();
  c->add_option("--close-gap", g.options.close_gap,
                "No cracks: neighbours at most this many plane steps apart are one surface, closed by walls across the planes "
                "and by closing the rendered view (0 = off)")
      ->capture_default_str();
  c->add_option("--crack-radius", g.options.crack_radius, "Widest crack closed in the rendered view is 2R px (0 = off)")->capture_default_str();
  AddEnumOption(c, "--missing-depth", &g.options.missing_depth, kMissingDepthNames,
                "Pixels of a depth file without a value (0, 65535 in 16-bit depth, NaN, inf): complete (up to 2 px from a "
                "value: the depth of the neighbour of the nearest colour; farther: as fill) | fill (not rendered: what they "
                "show in img2 is filled and marked, their flow invalid) | farthest (rendered at the farthest valid "
                "neighbour's depth)");
  c->add_option("--max-fill", g.options.budget.max_fill,
                "Fill budget: a sampled motion filling more than this share of img2 is redrawn (4 times) from the seed, then "
                "scaled down until it fits (>= 1: off)")
      ->capture_default_str();
  c->add_flag("--save-depth", run.writer.save_depth, "Also write depth1.pfm and depth2.pfm");
  c->add_flag("--preview", run.writer.preview, "Also write preview.png: img1 | img2 over flow colour | masks (occ red, hole blue)");
  c->add_option("--threads", a.threads, "Threads in all (0 = all cores)")->capture_default_str();
  c->add_option("--workers", run.workers, "Pairs made at once (0 = one per thread), from one photo or several; the threads are shared among them")
      ->capture_default_str();
  c->add_option("--list", a.list, "A text file of photo paths, one per line (instead of --images)");
  c->add_flag("--resume", run.resume, "Continue an interrupted run in --out: remove unfinished samples, skip finished ones");
  c->add_flag("--overwrite", run.overwrite, "Start again over an existing dataset in --out");
  c->add_option("--max-failures", run.max_failures, "Stop once more inputs than this have failed (-1 = never)")->capture_default_str();
  c->add_option("--shard", a.shard, "Process shard i of n (i/n); default from SLURM_ARRAY_TASK_ID/COUNT or JOB_COMPLETION_INDEX");
  c->add_option("--shard-count", a.shard_count, "Number of shards when taken from JOB_COMPLETION_INDEX (Kubernetes)");
  c->add_option("--shard-size", run.tar_shard_size, "Samples per .tar with --layout webdataset")->capture_default_str();
  c->add_option("--max-megapixels", in.max_megapixels,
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
