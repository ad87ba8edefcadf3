// `flowanything eval`: benchmark metrics of predicted flows against ground truth.
#include <iostream>
#include <memory>

#include "flowanything/cli/commands.h"
#include "flowanything/eval/flow_eval.h"
#include "flowanything/io/file.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

struct EvalArgs {
  std::string pred, gt, valid, occ, json_out;
  bool json = false, per_image = false;
};

int RunEval(const EvalArgs& a) {
  int unmatched = 0;
  const std::vector<EvalItem> items = MatchEvalInputs(a.pred, a.gt, a.valid, a.occ, &unmatched);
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
  c->add_option("--pred", a.pred, "Predicted flow file, or a folder (matched to --gt by relative path without extension)")
      ->required();
  c->add_option("--gt", a.gt, "Ground-truth flow file or folder")->required();
  c->add_option("--valid", a.valid, "Mask file or folder: evaluate only where non-zero (besides the truth's own valid pixels)");
  c->add_option("--occ", a.occ, "Occlusion mask file or folder (non-zero = occluded): adds noc / occ results");
  c->add_flag("--json", a.json, "Print JSON instead of the table");
  c->add_option("--json-out", a.json_out, "Also write the JSON to this file");
  c->add_flag("--per-image", a.per_image, "Table: also one row per image");
  return [args] { return RunEval(*args); };
}

}  // namespace fa
