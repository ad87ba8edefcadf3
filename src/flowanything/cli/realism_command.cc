// `flowanything realism`: our rendering of a real second view against the real one (docs/realism.md).
#include <cstdio>
#include <fstream>
#include <iostream>

#include "flowanything/cli/commands.h"
#include "flowanything/cli/option_parsing.h"
#include "flowanything/inpaint/inpainter.h"
#include "flowanything/controllers/realism.h"
#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"

namespace fa {
namespace {

struct RealismArgs {
  std::string stereo, json;
  std::vector<std::string> rgbd;  // IMAGE DEPTH
  std::string second, intrinsics, intrinsics2, pose;
  double depth_scale = 1.0;
  std::vector<std::string> inpaint = {kDefaultInpainter};
  RealismOptions options;
  int threads = 0;
};

int RunRealism(const RealismArgs& a) {
  SetNumThreads(a.threads);
  if (a.stereo.empty() == a.rgbd.empty()) throw Error("give a stereo folder, or --rgbd IMAGE DEPTH with --second, --intrinsics and --pose");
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
  const RealismReport report = EvaluateRealism(scene, a.inpaint, a.options);
  std::fputs(report.Table().c_str(), stdout);
  if (!a.json.empty()) {
    std::ofstream f(a.json);
    if (!(f << report.Json().dump(2) << "\n")) throw FileError(a.json, "cannot write the JSON report");
  }
  return 0;
}

}  // namespace

std::function<int()> AddRealismCommand(CLI::App& app) {
  auto args = std::make_shared<RealismArgs>();
  RealismArgs& a = *args;
  CLI::App* c = app.add_subcommand(
      "realism",
      "Render the right view of a rectified stereo pair with disparity (Middlebury layout: left, right, disp_left.pfm, "
      "calib.txt) and report PSNR / SSIM against the real right image on covered, disoccluded and out-of-frame pixels, "
      "beside forward splatting + Telea");
  c->add_option("stereo", a.stereo, "Stereo folder (Middlebury layout)");
  c->add_option("--rgbd", a.rgbd, "Instead: an RGB-D frame, IMAGE DEPTH (metric depth after --depth-scale)")->expected(2);
  c->add_option("--second", a.second, "With --rgbd: the real second frame");
  c->add_option("--intrinsics", a.intrinsics, "With --rgbd: fx,fy,cx,cy of the first frame");
  c->add_option("--intrinsics2", a.intrinsics2, "With --rgbd: of the second frame (default: the same)");
  c->add_option("--pose", a.pose, "With --rgbd: the second camera's motion X_2 = R X_1 + t: tx,ty,tz,ax,ay,az or 12 numbers");
  c->add_option("--depth-scale", a.depth_scale, "With --rgbd: depth file value times S = metres")->capture_default_str();
  c->add_option("--inpaint", a.inpaint, "Fillers to compare (" + InpainterNames() + ", mpi = the MPI's own background completion)")
      ->delimiter(',')
      ->capture_default_str();
  c->add_option("--json", a.json, "Also write the report as JSON to FILE");
  c->add_option("--planes", a.options.planes, "MPI planes")->capture_default_str();
  c->add_option("--close-gap", a.options.close_gap, "Crack closing: largest neighbour gap in plane steps that counts as one surface (0 = off)")
      ->capture_default_str();
  c->add_option("--crack-radius", a.options.crack_radius, "Crack closing of the rendered view, px (0 = off)")->capture_default_str();
  c->add_option("--save", a.options.save_dir, "Also write each method's rendered view and the region masks (regions.png) into DIR");
  c->add_option("--threads", a.threads, "Threads (0 = all cores)")->capture_default_str();
  return [args] { return RunRealism(*args); };
}

}  // namespace fa
