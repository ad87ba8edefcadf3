// `flowanything flow`: optical flow of image pairs with a network (RAFT, SEA-RAFT) or an OpenCV
// method; one pair, two folders, a list of pairs, consecutive frames of a folder or a video.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <tuple>

#include "flowanything/cli/commands.h"
#include "flowanything/cli/option_parsing.h"
#include "flowanything/estimation/flow_inputs.h"
#include "flowanything/estimation/flow_method.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/util/error.h"
#include "flowanything/util/progress.h"
#include "flowanything/viz/colour_wheel.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

struct FlowArgs {
  std::vector<std::string> images;  // positional IMG1 IMG2
  std::vector<std::string> folders;
  std::string list, frames, video, out, format = "flo", tile;
  FlowMethodOptions method;
  bool viz = false, backward = false, quiet = false;
  double max_flow = 0;
};

// Writes through io/file.h's temporary NAME.partial, renamed into place: never half a file.
template <typename F>
void WriteAtomically(const fs::path& path, F write) {
  AtomicFile f(path.string());
  f.WriteWith(write);
  f.Commit();
}

// A flow file in the format of its final name's extension (the temporary's is ".partial").
void WriteFlowAtomically(const fs::path& path, const cv::Mat2f& flow) {
  const FlowFileFormat format = FlowFormatOf(path.string());
  WriteAtomically(path, [&](const std::string& p) { WriteFlowFile(p, format, flow); });
}

struct Outputs {
  fs::path flow, viz, backward, occ, uncertainty;
};

Outputs OutputsFor(const fs::path& flow) {
  const fs::path dir = flow.parent_path(), stem = flow.stem(), ext = flow.extension();
  return {flow, dir / (stem.string() + "_viz.png"), dir / (stem.string() + "_backward" + ext.string()),
          dir / (stem.string() + "_occ.png"), dir / (stem.string() + "_uncertainty.pfm")};
}

void EstimateOne(const FlowMethod& method, const cv::Mat3b& img1, const cv::Mat3b& img2, const Outputs& o, const FlowArgs& a) {
  const FlowEstimate f = method.Estimate(img1, img2);
  WriteFlowAtomically(o.flow, f.flow);
  if (a.viz) WriteAtomically(o.viz, [&](const std::string& p) { WritePng(p, FlowToColour(f.flow, a.max_flow)); });
  if (!f.info.empty()) WriteAtomically(o.uncertainty, [&](const std::string& p) { WritePfm(p, UncertaintyFromInfo(f.info)); });
  if (a.backward) {
    const FlowEstimate b = method.Estimate(img2, img1);
    WriteFlowAtomically(o.backward, b.flow);
    const cv::Mat1b occ = ForwardBackwardOcclusion(f.flow, b.flow);
    WriteAtomically(o.occ, [&](const std::string& p) { WritePng(p, occ * 255); });
  }
}

cv::Mat3b Photo(const std::string& path) { return ReadPhoto(path); }

int RunFlow(FlowArgs a) {
  const int sources = (a.images.empty() ? 0 : 1) + (a.folders.empty() ? 0 : 1) + (a.list.empty() ? 0 : 1) +
                      (a.frames.empty() ? 0 : 1) + (a.video.empty() ? 0 : 1);
  if (sources != 1) throw Error("give one input: IMG1 IMG2, --folders DIR1 DIR2, --list FILE, --frames DIR or --video FILE");
  if (!a.images.empty() && a.images.size() != 2) throw Error("give two images: IMG1 IMG2");
  if (!a.folders.empty() && a.folders.size() != 2) throw Error("--folders: give two folders");
  if (!(a.max_flow >= 0)) throw Error("--max-flow: must be a number >= 0");
  if (!a.tile.empty()) std::tie(a.method.tile_h, a.method.tile_w) = ParseSizePair(a.tile, "--tile");
  const std::string ext = "." + a.format;
  if (!IsFlowFileName("x" + ext)) throw Error("--format: unknown flow format '" + a.format + "' (flo, png, pfm, npy, flo5)");
  a.method.Check();
  // The inputs are listed and checked before the model loads.
  std::vector<FlowPairInput> pairs;
  std::vector<cv::Mat> frames;
  if (!a.images.empty()) {
    if (!IsFlowFileName(a.out)) throw Error("--out: " + a.out + " is not a flow file name (.flo .png .pfm .npy .flo5)");
    pairs.push_back({fs::path(a.out).stem().string(), a.images[0], a.images[1]});
  } else if (!a.folders.empty()) {
    pairs = PairsFromFolders(a.folders[0], a.folders[1]);
  } else if (!a.list.empty()) {
    pairs = PairsFromList(a.list);
  } else if (!a.frames.empty()) {
    pairs = PairsFromFrames(a.frames);
  } else {
    pairs = PairsFromVideo(a.video, &frames);
  }
  const std::unique_ptr<FlowMethod> method = MakeFlowMethod(a.method);
  const bool one = !a.images.empty();
  if (!one) {
    std::error_code ec;
    fs::create_directories(a.out, ec);
    if (!fs::is_directory(a.out, ec)) throw FileError(a.out, "cannot create the output folder");
  } else if (fs::path(a.out).has_parent_path()) {
    std::error_code ec;
    fs::create_directories(fs::path(a.out).parent_path(), ec);
  }
  ProgressBar progress(static_cast<long>(pairs.size()), "pairs", a.quiet || one);
  for (const FlowPairInput& p : pairs) {
    const cv::Mat3b img1 = p.frame1 >= 0 ? cv::Mat3b(frames[p.frame1]) : Photo(p.img1);
    const cv::Mat3b img2 = p.frame2 >= 0 ? cv::Mat3b(frames[p.frame2]) : Photo(p.img2);
    if (img1.size() != img2.size())
      throw FileError(p.img2.empty() ? a.video : p.img2, "is " + std::to_string(img2.cols) + "x" + std::to_string(img2.rows) +
                                                             " but " + (p.img1.empty() ? "the previous frame" : p.img1) +
                                                             " is " + std::to_string(img1.cols) + "x" + std::to_string(img1.rows));
    EstimateOne(*method, img1, img2, OutputsFor(one ? fs::path(a.out) : fs::path(a.out) / (p.name + ext)), a);
    progress.Add();
  }
  progress.Finish();
  if (!a.quiet && !one) std::fprintf(stderr, "flowanything: %zu flow(s) by %s in %s\n", pairs.size(), method->name().c_str(), a.out.c_str());
  return 0;
}

}  // namespace

std::function<int()> AddFlowCommand(CLI::App& app) {
  auto args = std::make_shared<FlowArgs>();
  FlowArgs& a = *args;
  CLI::App* c = app.add_subcommand(
      "flow", "Optical flow of image pairs: RAFT / SEA-RAFT networks from their released checkpoints, or OpenCV methods\n"
              "(DIS, Farneback, DeepFlow). Writes flows (any format by extension), colour pictures, SEA-RAFT's uncertainty,\n"
              "and with --backward the backward flow and a forward-backward occlusion mask.");
  c->add_option("images", a.images, "IMG1 IMG2 (with --out FLOW_FILE)")->expected(0, 2);
  c->add_option("--folders", a.folders, "Two folders: pairs of images with the same file name")->expected(2);
  c->add_option("--list", a.list, "A text file of pairs, 'IMG1 IMG2' per line");
  c->add_option("--frames", a.frames, "A folder of frames: flow between consecutive images (sorted by name)");
  c->add_option("--video", a.video, "A video file: flow between consecutive frames (OpenCV VideoCapture)");
  c->add_option("--out", a.out, "Flow file for one pair; otherwise an output folder")->required();
  c->add_option("--format", a.format, "Flow format of folder outputs: flo | png (KITTI) | pfm | npy | flo5")->capture_default_str();
  c->add_option("--model", a.method.model, "raft | raft-small | sea-raft-s | sea-raft-m | sea-raft-l | flowformer++ | CONFIG.json | dis-ultrafast | dis-fast | dis-medium | farneback | deepflow")
      ->capture_default_str();
  c->add_option("--weights", a.method.weights, "Network checkpoint: the official .pth (RAFT's with module.) or .safetensors");
  c->add_option("--iters", a.method.iters, "Refinement iterations (0: the model's default: RAFT 12... see docs/networks.md)")->capture_default_str();
  c->add_option("--threads", a.method.threads, "Threads")->capture_default_str();
  c->add_option("--scale", a.method.scale, "SEA-RAFT: run at 2^S of the input size like its calc_flow (default: the config's; the spring presets use -1)");
  c->add_option("--tile", a.tile, "Networks: tiled inference with H,W tiles blended by Gaussian weights, as FlowFormer++'s official evaluation (e.g. 432,960); default: the whole image");
  c->add_option("--device", a.method.device, "Networks: cpu, cuda, cuda:N or auto (a GPU when this build has CUDA and the machine a GPU)")
      ->capture_default_str();
  c->add_flag("--on-demand-corr", a.method.on_demand_corr, "Compute the correlation on demand (same results, far less memory: large images)");
  c->add_flag("--exact", a.method.exact, "Networks: bit for bit the official outputs (default: fast numerics, e.g. Winograd 3x3 convolutions where the CPU has them: within 1e-4 px of them)");
  c->add_flag("--viz", a.viz, "Also write a colour picture of each flow (NAME_viz.png)");
  c->add_option("--max-flow", a.max_flow, "Colour scale of --viz in pixels (0: each flow's maximum)")->capture_default_str();
  c->add_flag("--backward", a.backward, "Also the backward flow (NAME_backward.EXT) and a forward-backward occlusion mask (NAME_occ.png)");
  c->add_flag("--quiet,-q", a.quiet, "No progress bar");
  return [args] { return RunFlow(*args); };
}

}  // namespace fa
