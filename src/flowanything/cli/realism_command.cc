// `flowanything realism`: our rendering of a real second view against the real one (docs/realism.md).
#include <cstdio>
#include <fstream>
#include <iostream>

#include "flowanything/cli/commands.h"
#include "flowanything/cli/option_parsing.h"
#include "flowanything/inpaint/inpainter.h"
#include "flowanything/controllers/realism.h"
#include "flowanything/io/file.h"
#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"

namespace fa {
namespace {

struct RealismArgs {
  std::string stereo, json, sequence, pairs;
  int gap = 0;
  std::vector<std::string> rgbd;  // IMAGE DEPTH
  std::string second, intrinsics, intrinsics2, pose;
  double depth_scale = 1.0;
  std::vector<std::string> inpaint = {kDefaultInpainter};
  RealismOptions options;
  int threads = 0;
};

int RunRealism(const RealismArgs& a) {
  SetNumThreads(a.threads);
  if (!a.stereo.empty() + !a.rgbd.empty() + !a.sequence.empty() != 1)
    throw Error("give one of: a stereo folder, --rgbd IMAGE DEPTH (with --second, --intrinsics, --pose), --sequence DIR");
  if (a.sequence.empty() && (!a.pairs.empty() || a.gap != 0)) throw Error("--pairs and --gap need --sequence");
  RealismReport report;
  nlohmann::json per_pair = nlohmann::json::array();
  if (!a.sequence.empty()) {
    const RgbdSequence seq = ReadRgbdSequence(a.sequence);
    if (!a.pairs.empty() && a.gap != 0) throw Error("give --pairs or --gap, not both");
    if (a.gap < 0) throw Error("--gap: must be at least 1");
    const std::vector<std::pair<int, int>> pairs =
        !a.pairs.empty() ? ParseFramePairs(a.pairs, "pairs") : PairsWithGap(seq, a.gap > 0 ? a.gap : 5);
    std::vector<RealismReport> reports;
    for (const auto& [from, to] : pairs) {
      RealismOptions o = a.options;
      if (!o.save_dir.empty()) o.save_dir += "/" + std::to_string(from) + "-" + std::to_string(to);
      reports.push_back(EvaluateRealism(SequenceScene(seq, from, to), a.inpaint, o));
      per_pair.push_back(reports.back().Json());
    }
    report = PoolReports(reports, a.sequence);
  } else {
    RealismScene scene;
    if (!a.stereo.empty()) {
      scene = StereoScene(ReadStereoPair(a.stereo));
    } else {
      if (a.second.empty() || a.intrinsics.empty() || a.pose.empty())
        throw Error("--rgbd needs --second IMAGE, --intrinsics fx,fy,cx,cy and --pose (the second camera's motion)");
      const Intrinsics k = ParseIntrinsicsText(a.intrinsics, "--intrinsics");
      const Intrinsics k2 = a.intrinsics2.empty() ? k : ParseIntrinsicsText(a.intrinsics2, "--intrinsics2");
      scene = RgbdScene(a.rgbd[0], a.rgbd[1], a.depth_scale, k, a.second, ParseRigidMotion(a.pose, "--pose"), &k2);
    }
    report = EvaluateRealism(scene, a.inpaint, a.options);
  }
  std::fputs(report.Table().c_str(), stdout);
  if (!a.json.empty()) {
    nlohmann::json j = report.Json();
    if (!per_pair.empty()) j["per_pair"] = per_pair;
    const std::string text = j.dump(2) + "\n";
    WriteFileBytes(a.json, text.data(), text.size());
  }
  return 0;
}

}  // namespace

std::function<int()> AddRealismCommand(CLI::App& app) {
  auto args = std::make_shared<RealismArgs>();
  RealismArgs& a = *args;
  CLI::App* c = app.add_subcommand(
      "realism",
      "Render a real second view (the right image of a rectified stereo pair in the Middlebury layout, the second frame "
      "of an RGB-D pair, or pairs of an RGB-D sequence) with the generator and report PSNR / SSIM per region (covered, "
      "stretched, revealed, missing depth, out of frame) and the fill mask's recall per region, beside forward "
      "splatting + Telea");
  c->add_option("stereo", a.stereo, "Stereo folder (Middlebury layout)");
  c->add_option("--sequence", a.sequence,
                 "Instead: an RGB-D sequence in the 7-Scenes layout (frame-NNNNNN.color.png, .depth.png in mm, .pose.txt "
                 "camera-to-world, camera-intrinsics.txt); regions from the true geometry, pooled over the pairs");
  c->add_option("--pairs", a.pairs, "With --sequence: the pairs to score, FROM:TO frame numbers, e.g. 180:185,180:190");
  c->add_option("--gap", a.gap, "With --sequence: every frame with the one N places later (default 5 when no --pairs)");
  c->add_option("--rgbd", a.rgbd, "Instead: an RGB-D frame, IMAGE DEPTH (metric depth after --depth-scale)")->expected(2);
  c->add_option("--second", a.second, "With --rgbd: the real second frame");
  c->add_option("--intrinsics", a.intrinsics, "With --rgbd: fx,fy,cx,cy of the first frame");
  c->add_option("--intrinsics2", a.intrinsics2, "With --rgbd: of the second frame (default: the same)");
  c->add_option("--pose", a.pose, "With --rgbd: the second camera's motion X_2 = R X_1 + t: tx,ty,tz,ax,ay,az or 12 numbers");
  c->add_option("--depth-scale", a.depth_scale, "With --rgbd: depth file value times S = metres")->capture_default_str();
  c->add_option("--inpaint", a.inpaint, "Fillers to compare (" + InpainterNames() + ")")
      ->delimiter(',')
      ->capture_default_str();
  c->add_option("--json", a.json, "Also write the report as JSON to FILE");
  c->add_option("--planes", a.options.planes, "MPI planes")->capture_default_str();
  c->add_option("--close-gap", a.options.close_gap, "Crack closing: largest neighbour gap in plane steps that counts as one surface (0 = off)")
      ->capture_default_str();
  c->add_option("--crack-radius", a.options.crack_radius, "Crack closing of the rendered view, px (0 = off)")->capture_default_str();
  c->add_option("--save", a.options.save_dir, "Also write into DIR (per pair with --sequence): the real second view (second.png), the regions (regions.png), each method's rendered view and fill mask, and for ours the fill reasons (FillReason x 50) and the rendered depth (16-bit, mm)");
  c->add_option("--edge-band", a.options.edge_band,
                 "With --sequence: pixels whose true region changes when their first-frame position moves by this many px "
                 "form the edge region, outside the fill mask's recall and precision")
      ->capture_default_str();
  c->add_option("--threads", a.threads, "Threads (0 = all cores)")->capture_default_str();
  return [args] { return RunRealism(*args); };
}

}  // namespace fa
