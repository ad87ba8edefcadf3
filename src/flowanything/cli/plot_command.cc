// `flowanything plot RUN_DIR`: the curves of a training run (RUN_DIR/log.jsonl) as one PNG and one
// self-contained HTML page.
#include <cstdio>
#include <memory>
#include <string>

#include "flowanything/cli/commands.h"
#include "flowanything/report/training_curves.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

struct PlotArgs {
  std::string run_dir, out_png, out_html;
  int smooth = 0;
};

int RunPlot(const PlotArgs& a) {
  if (a.smooth < 0 || a.smooth > 1000000)
    throw Error("--smooth: must be in 0..1000000 (0: automatic, 1: no running mean), got " + std::to_string(a.smooth));
  CurvesOptions o;
  o.smooth = a.smooth;
  const PlotResult r = PlotTrainingRun(a.run_dir, a.out_png, a.out_html, o);
  const TrainingLog& log = r.log;
  std::string sets;
  for (const std::string& s : log.val_sets) sets += (sets.empty() ? "" : ", ") + s;
  std::printf("%d train line(s), steps %.0f to %.0f; %d val line(s)%s%s\n", log.train_lines, log.first_step,
              log.last_step, log.val_lines, sets.empty() ? "" : ": ", sets.c_str());
  if (r.smooth_window > 1) std::printf("running mean over %d train points\n", r.smooth_window);
  std::printf("png:  %s\nhtml: %s\n", r.png.c_str(), r.html.c_str());
  return 0;
}

}  // namespace

std::function<int()> AddPlotCommand(CLI::App& app) {
  auto args = std::make_shared<PlotArgs>();
  PlotArgs& a = *args;
  CLI::App* c = app.add_subcommand(
      "plot",
      "Curves of a training run from RUN_DIR/log.jsonl: train loss (log scale), train and validation EPE per set,\n"
      "3px accuracy, learning rate, gradient norm and samples/s, with a running mean beside the noisy train curves.\n"
      "Writes one PNG and one self-contained HTML page (inline SVG; last validation figures per set and\n"
      "RUN_DIR/config.json as tables), each whole or not at all. Works on a run still in progress.");
  c->add_option("RUN_DIR", a.run_dir, "Training run folder (with log.jsonl; written by `flowanything train`)")->required();
  c->add_option("--out-png", a.out_png, "PNG path (default RUN_DIR/curves.png)");
  c->add_option("--out-html", a.out_html, "HTML path (default RUN_DIR/curves.html)");
  c->add_option("--smooth", a.smooth,
                "Running-mean window in train points for the noisy curves (0: automatic, a 20th of the points, at "
                "most 500; 1: raw only)")
      ->capture_default_str();
  return [args] { return RunPlot(*args); };
}

}  // namespace fa
