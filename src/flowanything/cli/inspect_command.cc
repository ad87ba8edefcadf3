// `flowanything inspect DATASET`: an HTML + JSON report on a generated dataset.
#include <cstdio>
#include <iostream>
#include <memory>

#include "flowanything/cli/commands.h"
#include "flowanything/report/dataset_report.h"
#include "flowanything/io/file.h"
#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"

namespace fa {
namespace {

struct InspectArgs {
  std::string dataset, html, json;
  int worst = 6, threads = 0;
};

double Num(const nlohmann::json& j, const char* a, const char* b) {
  return j[a][b].is_number() ? j[a][b].get<double>() : std::numeric_limits<double>::quiet_NaN();
}

int RunInspect(const InspectArgs& a) {
  if (a.threads < 0 || a.threads > 4096) throw Error("--threads: must be in 0..4096 (0: all cores), got " + std::to_string(a.threads));
  if (a.worst < 0 || a.worst > 100000) throw Error("--worst: must be in 0..100000, got " + std::to_string(a.worst));
  SetNumThreads(a.threads);
  ReportOptions o;
  o.worst = a.worst;
  const DatasetReport r = InspectDataset(a.dataset, o);
  const std::string html = a.html.empty() ? a.dataset + "/report.html" : a.html;
  const std::string json = a.json.empty() ? a.dataset + "/report.json" : a.json;
  WriteFileBytes(html, r.html.data(), r.html.size());
  const std::string text = r.json.dump(2) + "\n";
  WriteFileBytes(json, text.data(), text.size());
  const nlohmann::json& j = r.json;
  std::printf("%d sample(s) from %d source image(s)\n", j["samples"].get<int>(), j["source_images"].get<int>());
  std::printf("agreement PSNR (dB): min %.2f, median %.2f, max %.2f\n", Num(j, "agreement_psnr", "min"),
              Num(j, "agreement_psnr", "median"), Num(j, "agreement_psnr", "max"));
  std::printf("mean |F| (px): median %.2f; occluded: median %.2f %%; holes: median %.2f %%\n", Num(j, "flow_mean", "median"),
              100 * Num(j, "occluded_fraction", "median"), 100 * Num(j, "hole_fraction", "median"));
  if (j["manifest_stats_mismatches"].get<int>() > 0)
    std::printf("warning: %d sample(s) whose manifest stats differ from their files\n", j["manifest_stats_mismatches"].get<int>());
  std::printf("report: %s\njson:   %s\n", html.c_str(), json.c_str());
  return 0;
}

}  // namespace

std::function<int()> AddInspectCommand(CLI::App& app) {
  auto args = std::make_shared<InspectArgs>();
  InspectArgs& a = *args;
  CLI::App* c = app.add_subcommand(
      "inspect",
      "Report on a generated dataset: counts, |F| histogram, occluded and hole fractions, label/image agreement\n"
      "(PSNR of img1 vs img2 at x + F), the worst samples with thumbnails, and the manifest's settings");
  c->add_option("dataset", a.dataset, "Dataset folder (with manifest.jsonl)")->required();
  c->add_option("--html", a.html, "HTML report path (default DATASET/report.html)");
  c->add_option("--json", a.json, "JSON report path (default DATASET/report.json)");
  c->add_option("--worst", a.worst, "Samples shown with thumbnails, lowest agreement first")->capture_default_str();
  c->add_option("--threads", a.threads, "Worker threads (0 = all cores)")->capture_default_str();
  return [args] { return RunInspect(*args); };
}

}  // namespace fa
