// `flowanything eval`: benchmark metrics of predicted flows against ground truth.
#include <iostream>
#include <memory>
#include <tuple>

#include <cstdlib>
#include <filesystem>

#include "flowanything/cli/commands.h"
#include "flowanything/cli/option_parsing.h"
#include "flowanything/datasets/benchmarks.h"
#include "flowanything/estimation/flow_method.h"
#include "flowanything/io/file_ref.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/util/progress.h"
#include "flowanything/eval/flow_eval.h"
#include "flowanything/io/file.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

struct EvalArgs {
  std::string pred, gt, valid, occ, json_out;
  bool json = false, per_image = false;
  // --model: estimate on a benchmark folder first.
  FlowMethodOptions method;
  bool with_model = false;
  std::string benchmark = "generated", data, pass = "clean", pred_out;
  std::string tile = "official";  // H,W | none | official (the model's official protocol on the benchmark)
  bool quiet = false;
};

// Runs the model on every pair of the benchmark, writing NAME.flo under pred_dir, and returns the
// evaluation items (the predictions, and the benchmark's truth and masks where they are).
std::vector<EvalItem> PredictBenchmark(const EvalArgs& a, const std::string& pred_dir) {
  // The official protocol for what the user left open (iterations, scale, padding, tiles).
  FlowMethodOptions m = a.method;
  const EvalProtocol protocol = OfficialEvalProtocol(m.model, a.benchmark);
  if (m.iters == 0) m.iters = protocol.iters;
  m.kitti_padding = protocol.kitti_padding;
  if (a.tile == "official") m.tile_h = protocol.tile_h, m.tile_w = protocol.tile_w;
  else if (a.tile != "none") std::tie(m.tile_h, m.tile_w) = ParseSizePair(a.tile, "--tile");
  if (!m.scale && m.tile_h == 0) m.scale = protocol.scale;  // tiles run at full resolution
  m.Check();
  if (!a.quiet)
    std::cerr << "flowanything: " << m.model << " on " << a.benchmark << ": " << (m.iters ? std::to_string(m.iters) : "default")
              << " iterations" << (m.scale ? ", scale " + std::to_string(*m.scale) : "") << (m.kitti_padding ? ", KITTI padding" : "")
              << (m.tile_h ? ", tiles " + std::to_string(m.tile_h) + "x" + std::to_string(m.tile_w) : "") << "\n";
  const std::vector<SampleRef> pairs = ListBenchmark(ParseBenchmarkKind(a.benchmark), a.data, a.pass);
  const std::unique_ptr<FlowMethod> method = MakeFlowMethod(m);
  ProgressBar progress(static_cast<long>(pairs.size()), "pairs", a.quiet);
  std::vector<EvalItem> items;
  for (const SampleRef& p : pairs) {
    const fs::path pred = fs::path(pred_dir) / (p.id + ".flo");
    std::error_code ec;
    fs::create_directories(pred.parent_path(), ec);
    // Files and tar members alike are read where they are (nothing is extracted).
    const FlowEstimate e = method->Estimate(ReadPhotoRef(p.img1), ReadPhotoRef(p.img2));
    WriteFlowFile(pred.string(), e.flow);
    EvalItem item{p.id, FileRef::File(pred.string()), p.flow, p.valid, p.occ, p.noc};
    items.push_back(item);
    progress.Add();
  }
  progress.Finish();
  return items;
}

int RunEval(const EvalArgs& a) {
  int unmatched = 0;
  std::vector<EvalItem> items;
  std::string tmp;
  if (a.with_model) {
    if (!a.pred.empty() || !a.gt.empty()) throw Error("--model estimates the predictions: give --data (and --benchmark), not --pred/--gt");
    if (a.data.empty()) throw Error("--model needs --data FOLDER (a benchmark or generated dataset)");
    std::string dir = a.pred_out;
    if (dir.empty()) {
      char pattern[] = "/tmp/flowanything-eval-XXXXXX";
      if (!mkdtemp(pattern)) throw Error("cannot make a temporary folder for the predictions");
      dir = tmp = pattern;
    }
    try {
      items = PredictBenchmark(a, dir);
    } catch (...) {
      std::error_code ec;
      if (!tmp.empty()) fs::remove_all(tmp, ec);
      throw;
    }
  } else {
    if (a.pred.empty() || a.gt.empty()) throw Error("give --pred and --gt, or --model with --data");
    items = MatchEvalInputs(a.pred, a.gt, a.valid, a.occ, &unmatched);
  }
  struct Cleanup {
    std::string dir;
    ~Cleanup() {
      std::error_code ec;
      if (!dir.empty()) fs::remove_all(dir, ec);
    }
  } cleanup{tmp};
  const EvalResult r = Evaluate(items);
  if (unmatched > 0)
    std::cerr << "flowanything: note: " << unmatched << " prediction(s) in " << a.pred << " have no ground truth and were ignored\n";
  if (!a.json_out.empty()) {
    const std::string text = EvalJson(r).dump(2) + "\n";
    WriteFileBytes(a.json_out, text.data(), text.size());
  }
  if (a.json)
    std::cout << EvalJson(r).dump(2) << "\n";
  else
    std::cout << EvalTable(r, a.per_image);
  return 0;
}

}  // namespace

std::function<int()> AddEvalCommand(CLI::App& app) {
  auto args = std::make_shared<EvalArgs>();
  EvalArgs& a = *args;
  CLI::App* c = app.add_subcommand(
      "eval",
      "Benchmark metrics of predicted flow against ground truth: EPE, KITTI Fl-all, 1px/3px/5px, each both pooled\n"
      "over all pixels (KITTI devkit) and as the mean of per-image means (RAFT). Files: .flo .png (KITTI) .pfm .npy .flo5");
  c->add_option("--pred", a.pred, "Predicted flow file, or a folder (matched to --gt by relative path without extension)");
  c->add_option("--gt", a.gt, "Ground-truth flow file or folder");
  c->add_option("--model", a.method.model, "Estimate the predictions first with this model (see `flow --help`)")
      ->each([&a](const std::string&) { a.with_model = true; });
  c->add_option("--weights", a.method.weights, "With --model: the network checkpoint");
  c->add_option("--iters", a.method.iters, "With --model: refinement iterations (0: the official protocol's: RAFT Sintel 32, KITTI 24; the others their default)");
  c->add_option("--threads", a.method.threads, "With --model: threads")->capture_default_str();
  c->add_option("--scale", a.method.scale, "With --model: SEA-RAFT resolution 2^S (default: 0 on Sintel and KITTI, as its sintel/kitti configs; else the config's)");
  c->add_option("--device", a.method.device, "With --model: cpu, cuda, cuda:N or auto")->capture_default_str();
  c->add_flag("--exact", a.method.exact, "With --model: bit for bit the official outputs (default: fast numerics, e.g. Winograd 3x3 convolutions where the CPU has them)");
  c->add_option("--tile", a.tile, "With --model: H,W tiles blended by Gaussian weights, none, or official: the model's own protocol (FlowFormer++: Sintel 432,960, KITTI 376,720; the others untiled)")
      ->capture_default_str();
  c->add_option("--benchmark", a.benchmark, "With --model: layout of --data: sintel | kitti | middlebury | generated")->capture_default_str();
  c->add_option("--data", a.data, "With --model: the benchmark folder as downloaded (or a generated dataset)");
  c->add_option("--pass", a.pass, "With --benchmark sintel: clean | final")->capture_default_str();
  c->add_option("--pred-out", a.pred_out, "With --model: keep the predicted flows in this folder (NAME.flo)");
  c->add_flag("--quiet,-q", a.quiet, "No progress bar");
  c->add_option("--valid", a.valid, "Mask file or folder: evaluate only where non-zero (besides the truth's own valid pixels)");
  c->add_option("--occ", a.occ, "Occlusion mask file or folder (non-zero = occluded): adds noc / occ results");
  c->add_flag("--json", a.json, "Print JSON instead of the table");
  c->add_option("--json-out", a.json_out, "Also write the JSON to this file");
  c->add_flag("--per-image", a.per_image, "Table: also one row per image");
  return [args] { return RunEval(*args); };
}

}  // namespace fa
