#pragma once
// `flowanything inspect`: a look at a generated dataset as a whole. Every sample is read back from
// disk (not from the manifest's stats) and checked: flow statistics, occluded and hole fractions,
// and label/image agreement (PSNR of img1 against img2 sampled at x + F(x) over valid,
// non-occluded pixels). The report is one self-contained HTML file (images inline as data URIs,
// charts as inline SVG) and a JSON file with the same numbers.
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace fa {

struct ReportOptions {
  int worst = 6;           // samples shown with thumbnails, lowest agreement first
  int thumb_width = 200;   // thumbnail width in pixels
  int max_table_rows = 1000;  // the HTML's per-sample table (the JSON always lists all)
};

struct DatasetReport {
  nlohmann::json json;
  std::string html;
};

// |F| histogram bin edges in pixels (the last bin is open).
const std::vector<double>& FlowMagnitudeBinEdges();

DatasetReport InspectDataset(const std::string& dataset_dir, const ReportOptions& options = {});

}  // namespace fa
