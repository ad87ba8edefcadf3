#pragma once
// Reading back a dataset written by `flowanything generate`: its manifest.jsonl and the files each
// line names (either layout). Used by `viz --dataset` and `inspect`.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "flowanything/dataset/manifest_record.h"

namespace fa {

struct ManifestLine {
  int line_number = 0;  // 1-based, for errors
  nlohmann::json json;
  std::string id;
  ManifestRecord record;  // the typed fields of `json`
};

// Reads DIR/manifest.jsonl strictly; a missing file, a line that is not a manifest record (see
// ManifestRecord::FromJson: field types checked), or a repeated id is a fa::Error naming the
// manifest and line.
std::vector<ManifestLine> ReadManifest(const std::string& dataset_dir);

struct LoadedSample {
  std::string id;
  cv::Mat3b img1, img2;
  cv::Mat2f flow;
  cv::Mat1b valid, occ, hole;  // 0 / 1
};

// Loads one manifest line's files (paths relative to dataset_dir). Every path must resolve inside
// dataset_dir (no absolute paths, no "..", no link leading out): anything else is a fa::Error
// naming the line, and nothing outside is read. Sizes are checked against each other and against
// the line's width / height.
LoadedSample LoadSample(const std::string& dataset_dir, const ManifestLine& line);
// A per-sample folder with img1.png, img2.png, flow.flo (or flow.png), valid.png, occ.png, hole.png.
LoadedSample LoadSampleFolder(const std::string& sample_dir);

// `rel` (a path read from a dataset file) joined to `dir`, refused with fa::Error "WHERE: ..." when
// it is absolute, has a ".." component, or resolves (links followed) outside `dir`.
std::string ResolveInside(const std::string& dir, const std::string& rel, const std::string& where);

}  // namespace fa
