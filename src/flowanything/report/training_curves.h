#pragma once
// `flowanything plot RUN_DIR`: the curves of a training run, from the trainer's RUN_DIR/log.jsonl.
// A pure part turns the log's lines into series (per metric, (step, value) points) and those into
// panels (loss, EPE, 3px accuracy, learning rate, gradient norm, throughput), with a running mean
// beside the noisy raw train curves; the same panels are drawn into one PNG (OpenCV lines and
// text) and one self-contained HTML page (inline SVG, no scripts) with the last validation figures
// per set and the run's config.json as tables.
//
// The log's records are train/run_files.h's TrainLogLine and ValLogLine (the trainer writes them
// with the same ToJson): every field but kind and step may be missing or null (a NaN the trainer
// could not write); 1px/3px/5px are fractions in [0, 1], fl is a percentage.
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "flowanything/dataset/jsonl.h"

namespace fa {

struct CurvePoint {
  double step = 0, value = 0;
  bool operator==(const CurvePoint&) const = default;
};
using Series = std::vector<CurvePoint>;

struct TrainingLog {
  std::string path;                      // the log file, for messages
  std::map<std::string, Series> train;   // every numeric field of the train lines but "step"
  std::vector<std::string> val_sets;     // validation sets, in order of first appearance
  // set -> every numeric field of its val lines but "step" (epe, 1px, 3px, 5px, fl, pairs, ...)
  std::map<std::string, std::map<std::string, Series>> val;
  std::map<std::string, nlohmann::json> last_val;  // set -> its last val line
  int train_lines = 0, val_lines = 0;
  int ignored_lines = 0;  // other kinds, not objects, or without a numeric step
  double first_step = 0, last_step = 0;  // over train and val lines
};

// The series of `lines` (from ReadJsonLines). Lines are taken in file order; a line whose step is
// not after the last point of a series (a run resumed from an earlier checkpoint appends to the
// same log) first drops that series' points at or after its step, so the resumed run's curve
// replaces what it redid. A val line without "set" counts as set "val".
TrainingLog ParseTrainingLog(const std::vector<JsonLine>& lines, const std::string& path = "");

// RUN_DIR/log.jsonl read leniently (a last line cut short by a kill is dropped) and parsed. Throws
// fa::Error naming the file when it is missing, empty, not JSON lines, or holds no train line.
TrainingLog ReadTrainingLog(const std::string& log_path);

// Trailing running mean: point i gets the mean of the values of points max(0, i - window + 1)..i
// (fewer at the start), at its own step. window <= 1 returns `s`.
Series RunningMean(const Series& s, int window);

// The running-mean window for `requested` (0 = automatic: a 20th of the points, 1..500; 1 = none).
int SmoothWindow(int requested, size_t points);

// At most `max_points` points for drawing: a longer series becomes its first and last points and,
// between them, the min and the max of each of (max_points - 2) / 2 consecutive buckets (in step
// order), so spikes stay visible and the step range is kept.
Series Decimate(const Series& s, size_t max_points);

struct Rgb {
  unsigned char r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};
inline constexpr Rgb kTrainRawColour{158, 202, 225};   // raw train values (light blue)
inline constexpr Rgb kTrainMeanColour{31, 119, 180};   // their running mean, or raw when not smoothed
// Validation set k's colour (orange, green, red, purple, ...; cycles after ten).
Rgb ValSetColour(size_t k);

struct Curve {
  std::string label;  // legend text
  Series points;
  Rgb colour;
  bool markers = false;  // a dot at every point (validation)
  int thickness = 2;
};

struct Panel {
  std::string title;
  bool log_y = false;  // points with value <= 0 are not drawn
  std::vector<Curve> curves;
};

struct CurvesOptions {
  int smooth = 0;  // running-mean window in train points (SmoothWindow)
  int panel_width = 560, panel_height = 340;
  size_t max_points = 2000;  // per drawn curve (Decimate)
};

// The six panels, in drawing order: train loss (log y); EPE (train, val per set); % of pixels with
// EPE < 3 px (train, val per set); learning rate; gradient norm (log y); samples/s. Train curves of
// noisy metrics come as raw (kTrainRawColour) then running mean (kTrainMeanColour) when the window
// is over 1. The points are those drawn: non-positive values dropped on log axes, decimated.
std::vector<Panel> TrainingPanels(const TrainingLog& log, const CurvesOptions& options = {});

// One PNG-ready BGR image: a title bar, then the panels in a grid of 3 columns; panel i occupies
// CurvesPanelRect(options, i). A panel without curves says "no values to draw".
cv::Mat3b DrawTrainingCurves(const std::vector<Panel>& panels, const std::string& title, const CurvesOptions& options = {});
cv::Rect CurvesPanelRect(const CurvesOptions& options, int index);

// The HTML page: a summary of the run, one inline SVG per panel (one <polyline> per curve, with a
// data-series attribute holding its escaped label), the last validation figures per set, and
// `config` (RUN_DIR/config.json; null: absent) flattened into a table. `config_note` is shown when
// not empty (e.g. why config.json could not be read).
std::string TrainingCurvesHtml(const TrainingLog& log, const std::vector<Panel>& panels, const std::string& title,
                               const nlohmann::json& config, const std::string& config_note,
                               const CurvesOptions& options = {});

struct PlotResult {
  TrainingLog log;
  int smooth_window = 1;
  std::string png, html;  // the paths written
};

// Reads RUN_DIR/log.jsonl (and RUN_DIR/config.json if present), draws both outputs in memory, then
// writes them atomically (report_util.h WriteFilesAtomically): either both are replaced or neither.
// Empty paths mean RUN_DIR/curves.png and RUN_DIR/curves.html. Throws fa::Error naming the file:
// RUN_DIR missing or not a folder, the log missing, empty or without train lines, an output that
// cannot be written.
PlotResult PlotTrainingRun(const std::string& run_dir, const std::string& png_path = "", const std::string& html_path = "",
                           const CurvesOptions& options = {});

}  // namespace fa
