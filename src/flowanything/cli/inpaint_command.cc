// `flowanything inpaint DATASET`: the generative pass over the filled pixels of a dataset.
#include <cstdio>

#include "flowanything/cli/commands.h"
#include "flowanything/controllers/refine_pass.h"
#include "flowanything/models/network_models.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

struct InpaintArgs {
  std::string dataset, model;
  RefinePassOptions options;
  int threads = 0;
};

int RunInpaint(InpaintArgs& a) {
  if (a.threads < 0 || a.threads > 4096) throw Error("--threads: must be in 0..4096 (0: 1), got " + std::to_string(a.threads));
  if (a.options.batch < 1) throw Error("--batch: must be >= 1, got " + std::to_string(a.options.batch));
  if (a.options.limit < -1) throw Error("--limit: must be >= -1 (-1: all), got " + std::to_string(a.options.limit));
  if (!a.model.empty()) {
    if (!a.options.command.empty()) throw Error("give one of --inpaint-model and --inpaint-command");
    try {
      a.options.model = std::make_shared<const NetworkInpainter>(
          std::shared_ptr<const InferenceEngine>(LoadEngine(a.model, a.threads > 0 ? a.threads : 1)));
    } catch (const std::exception& e) {
      throw Error("--inpaint-model: " + a.model + ": " + FirstLine(e.what(), 400));
    }
  }
  const RefineSummary s = RefineDataset(a.dataset, a.options);
  if (!a.options.quiet)
    std::fprintf(stderr, "flowanything: inpaint: %ld refined, %ld already done, %ld without fill pixels; record: %s\n", s.refined,
                 s.skipped, s.empty, RefineRecordPath(a.dataset).c_str());
  return 0;
}

}  // namespace

std::function<int()> AddInpaintCommand(CLI::App& app) {
  auto args = std::make_shared<InpaintArgs>();
  InpaintArgs& a = *args;
  CLI::App* c = app.add_subcommand(
      "inpaint",
      "Refine the filled pixels (hole.png) of every img2 of a generated dataset in place, with a network or an external "
      "command (e.g. tools/inpaint/sd2_inpaint.py); only fill pixels change; resumable (DATASET/inpaint-done.txt)");
  c->add_option("dataset", a.dataset, "Dataset folder (any layout, with manifest.jsonl)")->required();
  c->add_option("--inpaint-command", a.options.command,
                "Shell command per sample: 'CMD {image} {mask} {out}' (mask 255 = fill; {image} has the fill pixels zeroed), or "
                "with {list}: per batch, a file of 'IMAGE<TAB>MASK<TAB>OUT' lines");
  c->add_option("--inpaint-model", a.model, "TorchScript inpainter in LaMa's big-lama.pt convention (image, mask) -> image");
  c->add_option("--batch", a.options.batch, "Samples per run of a {list} command")->capture_default_str();
  c->add_option("--exchange-format", a.options.exchange_ext, "Files handed to the command: png | ppm (mask .pgm)")
      ->capture_default_str();
  c->add_option("--limit", a.options.limit, "Stop after refining this many samples (-1: all)")->capture_default_str();
  c->add_option("--threads", a.threads, "Threads for --inpaint-model (0 = 1)")->capture_default_str();
  c->add_flag("--quiet,-q", a.options.quiet, "No summary line");
  return [args] { return RunInpaint(*args); };
}

}  // namespace fa
