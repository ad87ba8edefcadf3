#pragma once
// Evaluating predicted flows against ground truth, file by file or folder by folder, with the
// metrics of metrics.h. This is `flowanything eval` without the command line.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flowanything/eval/metrics.h"
#include "flowanything/io/file_ref.h"

namespace fa {

// One image: its prediction, truth and optional masks (empty = none), each a file or a member of a
// webdataset tar read in place (io/file_ref.h).
struct EvalItem {
  std::string name;  // relative path without extension (folders), the truth's file name, or the pair's id
  FileRef pred;      // predicted flow
  FileRef gt;        // ground-truth flow (its own valid pixels are the evaluated ones)
  FileRef valid;     // optional mask: evaluate only where non-zero
  FileRef occ;       // optional occlusion mask: non-zero = occluded (noc / occ results)
  FileRef noc;       // optional, instead of occ: KITTI's flow_noc; occluded = valid in gt but not in noc
};

// Two files, or two folders matched by relative path without extension (so a .flo prediction
// matches a KITTI .png truth); --valid / --occ then are a file or a folder matched the same way
// (any image extension). Every truth needs a prediction; predictions without truth are ignored and
// counted in *unmatched_pred. Errors name the file or folder.
std::vector<EvalItem> MatchEvalInputs(const std::string& pred, const std::string& gt, const std::string& valid,
                                      const std::string& occ, int* unmatched_pred = nullptr);

struct EvalImage {
  EvalItem item;
  FlowCounts all, noc, occ;  // evaluated pixels; noc / occ split only with an occlusion mask
};

struct EvalResult {
  std::vector<EvalImage> images;
  bool has_occ = false;
  SetMetrics all, noc, occ;
};

// Evaluated pixels: the truth's own valid pixels, and --valid's non-zero pixels when given; occ
// masks are non-zero where occluded (or, with `noc`, where the truth is valid and noc is not). Size mismatches and predictions without a flow at an
// evaluated pixel are errors naming the prediction file.
EvalImage EvaluateItem(const EvalItem& item);
EvalResult Evaluate(const std::vector<EvalItem>& items);

// {"images", "pixels", "epe", "fl_all", "px1", "px3", "px5" (each {"pooled", "per_image"}),
//  "regions": {"all", "noc", "occ"}, "per_image": [...], "conventions": {...}}
nlohmann::json EvalJson(const EvalResult& r);
// The human-readable table (per-image rows too with `per_image_rows`).
std::string EvalTable(const EvalResult& r, bool per_image_rows);

}  // namespace fa
