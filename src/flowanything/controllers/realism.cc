#include "flowanything/controllers/realism.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "flowanything/depth/scene_depth.h"
#include "flowanything/eval/agreement.h"
#include "flowanything/inpaint/inpainter.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/mpi/rgbd_mpi.h"
#include "flowanything/render/crack_closing.h"
#include "flowanything/render/forward_splat.h"
#include "flowanything/render/frame_mask.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

std::string FindFile(const std::string& dir, const std::vector<std::string>& exact, const std::string& contains) {
  for (const std::string& n : exact)
    if (fs::exists(fs::path(dir) / n)) return (fs::path(dir) / n).string();
  std::error_code ec;
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.find(contains) != std::string::npos && name.ends_with(".png")) found.push_back(e.path().string());
  }
  std::sort(found.begin(), found.end());
  if (found.empty()) throw FileError(dir, "no " + exact[0] + " or *" + contains + "*.png in the stereo folder");
  return found[0];
}

double Nan() { return std::numeric_limits<double>::quiet_NaN(); }

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

StereoPair ReadStereoPair(const std::string& dir) {
  if (!fs::is_directory(dir)) throw FileError(dir, "stereo folder does not exist");
  StereoPair s;
  s.dir = dir;
  s.left = ReadPhoto(FindFile(dir, {"im0.png"}, "left"));
  s.right = ReadPhoto(FindFile(dir, {"im1.png"}, "right"));
  const std::string disp = fs::exists(fs::path(dir) / "disp_left.pfm") ? dir + "/disp_left.pfm" : dir + "/disp0.pfm";
  if (!fs::exists(disp)) throw FileError(dir + "/disp_left.pfm", "missing (disparity of the left image, PFM)");
  cv::Mat d = ReadPfm(disp);
  if (d.channels() != 1) throw FileError(disp, "disparity must have one channel");
  s.disparity = d;
  if (s.disparity.size() != s.left.size() || s.right.size() != s.left.size())
    throw FileError(dir, "left, right and disparity sizes differ");
  const std::string calib = dir + "/calib.txt";
  std::ifstream f(calib);
  if (!f) throw FileError(calib, "missing (f, cx, cy, doffs, baseline_mm)");
  std::map<std::string, double> v;
  std::string line;
  while (std::getline(f, line)) {
    const size_t eq = line.find('=');
    if (line.empty() || line[0] == '#' || eq == std::string::npos) continue;
    const std::string key = line.substr(0, eq), val = line.substr(eq + 1);
    if (key == "cam0") {  // Middlebury: [f 0 cx; 0 f cy; 0 0 1]
      double a[9];
      std::string t = val;
      for (char& c : t)
        if (c == '[' || c == ']' || c == ';') c = ' ';
      std::istringstream is(t);
      for (double& x : a) is >> x;
      if (!is) throw FileError(calib, "cam0 is not a 3x3 matrix");
      v["f"] = a[0], v["cx"] = a[2], v["cy"] = a[5];
      continue;
    }
    try {
      v[key] = std::stod(val);
    } catch (const std::logic_error&) {
    }
  }
  if (v.count("baseline") && !v.count("baseline_mm")) v["baseline_mm"] = v["baseline"];
  for (const char* k : {"f", "cx", "cy", "doffs", "baseline_mm"})
    if (!v.count(k)) throw FileError(calib, std::string("has no ") + k);
  s.f = v["f"], s.cx = v["cx"], s.cy = v["cy"], s.doffs = v["doffs"], s.baseline_m = v["baseline_mm"] / 1000.0;
  if (!(s.f > 0 && s.baseline_m > 0)) throw FileError(calib, "f and baseline must be positive");
  return s;
}

cv::Mat1f StereoDepth(const StereoPair& s) {
  cv::Mat1f z(s.disparity.size(), 0.f);
  const double bf = s.baseline_m * s.f;
  for (int y = 0; y < z.rows; ++y)
    for (int x = 0; x < z.cols; ++x) {
      const float d = s.disparity(y, x);
      if (std::isfinite(d) && d > 0) z(y, x) = static_cast<float>(bf / (d + s.doffs));
    }
  return z;
}

ViewPair StereoViews(const StereoPair& s) {
  ViewPair v;
  v.source = {s.f, s.f, s.cx, s.cy};
  v.target = {s.f, s.f, s.cx + s.doffs, s.cy};
  v.target_width = s.left.cols;
  v.target_height = s.left.rows;
  v.motion = Rigid3::FromEuler(-s.baseline_m, 0, 0, 0, 0, 0);
  return v;
}

double MaskedSsim(const cv::Mat3b& a, const cv::Mat3b& b, const cv::Mat1b& mask) {
  if (cv::countNonZero(mask) == 0) return Nan();
  constexpr double c1 = (0.01 * 255) * (0.01 * 255), c2 = (0.03 * 255) * (0.03 * 255);
  cv::Mat af, bf;
  a.convertTo(af, CV_64F);
  b.convertTo(bf, CV_64F);
  auto blur = [](const cv::Mat& m) {
    cv::Mat o;
    cv::GaussianBlur(m, o, {11, 11}, 1.5, 1.5, cv::BORDER_REFLECT);
    return o;
  };
  const cv::Mat ma = blur(af), mb = blur(bf);
  const cv::Mat saa = blur(af.mul(af)) - ma.mul(ma), sbb = blur(bf.mul(bf)) - mb.mul(mb), sab = blur(af.mul(bf)) - ma.mul(mb);
  const cv::Mat num = (2 * ma.mul(mb) + c1).mul(2 * sab + c2);
  const cv::Mat den = (ma.mul(ma) + mb.mul(mb) + c1).mul(saa + sbb + c2);
  cv::Mat map;
  cv::divide(num, den, map);
  const cv::Scalar m = cv::mean(map, mask);
  return (m[0] + m[1] + m[2]) / 3;
}

void RealismOptions::Check() const {
  if (planes < 2 || planes > 1024) throw Error("realism: planes must be in 2..1024");
  if (close_gap < 0) throw Error("realism: close_gap must be >= 0");
  if (!(hole_coverage > 0 && hole_coverage <= 1)) throw Error("realism: hole_coverage must be in (0, 1]");
}

RealismScene StereoScene(const StereoPair& pair) {
  return {pair.dir, pair.left, pair.right, StereoDepth(pair), StereoViews(pair)};
}

RealismScene RgbdScene(const std::string& image, const std::string& depth, double depth_scale, const Intrinsics& k,
                       const std::string& second, const Rigid3& motion, const Intrinsics* second_k) {
  RealismScene s;
  s.source = image;
  s.image = ReadPhoto(image);
  s.second = ReadPhoto(second);
  if (s.second.size() != s.image.size()) throw FileError(second, "differs in size from " + image);
  if (!(depth_scale > 0) || !std::isfinite(depth_scale)) throw OptionError("depth_scale", ": must be a positive number");
  s.depth = ReadDepthFile(depth) * depth_scale;
  if (s.depth.size() != s.image.size()) throw FileError(depth, "differs in size from " + image);
  if (!(k.fx > 0 && k.fy > 0)) throw OptionError("intrinsics", ": fx and fy must be positive");
  s.views = {k, second_k ? *second_k : k, s.image.cols, s.image.rows, motion};
  return s;
}

RealismReport EvaluateStereoRealism(const StereoPair& pair, const std::vector<std::string>& fillers,
                                    const RealismOptions& o, RealismRegions* regions_out) {
  return EvaluateRealism(StereoScene(pair), fillers, o, regions_out);
}

RealismReport EvaluateRealism(const RealismScene& scene, const std::vector<std::string>& fillers,
                              const RealismOptions& o, RealismRegions* regions_out) {
  o.Check();
  const cv::Mat1f z = scene.depth;
  const ViewPair views = scene.views;
  RealismReport report;
  report.source = scene.source;
  report.width = scene.image.cols;
  report.height = scene.image.rows;

  // Both renderers get the same depth: unknown values filled from the farthest valid neighbour.
  const SceneDepth sd = MakeSceneDepth(z, DepthKind::kDepth, 1.0, scene.source);
  cv::Mat1f filled_z;
  cv::divide(1.0, sd.disparity, filled_z);
  auto t0 = std::chrono::steady_clock::now();
  const SplatResult splat = ForwardSplat(scene.image, filled_z, views);
  const double splat_ms = MsSince(t0);
  RealismRegions r;
  cv::morphologyEx(splat.hit, r.covered, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  {  // Unseen pixels split by where they would come from at the farthest depth rendered near them.
    RgbdMpiOptions plain;
    plain.planes = o.planes;
    const TargetView t = RenderTarget(BuildRgbdMpi(scene.image, sd.disparity, sd.p_min, sd.p_max, plain), views);
    cv::Mat1f depth = t.depth.clone();
    depth.setTo(0, r.covered == 0);
    r.out_of_frame = OutOfFrameFill(views, r.covered == 0, depth, scene.image.cols, scene.image.rows);
    r.disoccluded = (r.covered == 0) & (r.out_of_frame == 0);
    r.disoccluded /= 255;
  }
  auto score = [&](const cv::Mat3b& img, const cv::Mat1b& m) {
    RegionScore s;
    s.pixels = cv::countNonZero(m);
    s.psnr = s.pixels ? MaskedPsnr(img, scene.second, m) : Nan();
    s.ssim = MaskedSsim(img, scene.second, m);
    return s;
  };
  auto save = [&](const std::string& name, const cv::Mat& img) {
    if (!o.save_dir.empty()) WritePng(o.save_dir + "/" + name + ".png", img);
  };
  if (!o.save_dir.empty()) {
    fs::create_directories(o.save_dir);
    cv::Mat3b regions(r.covered.size(), cv::Vec3b(0, 0, 0));
    regions.setTo(cv::Scalar(90, 90, 90), r.covered);
    regions.setTo(cv::Scalar(0, 200, 255), r.disoccluded);
    regions.setTo(cv::Scalar(255, 80, 0), r.out_of_frame);
    save("regions", regions);
    save("right", scene.second);
  }
  auto row = [&](const std::string& name, const cv::Mat3b& img, double ms, double filled) {
    save(name, img);
    RealismRow w{name, score(img, r.covered), score(img, r.disoccluded), score(img, r.out_of_frame), ms, filled};
    report.rows.push_back(w);
  };
  row("forward-splat+telea", splat.image, splat_ms, 1.0 - cv::countNonZero(splat.hit) / double(splat.hit.total()));

  RgbdMpiOptions mo;
  mo.planes = o.planes;
  mo.close_gap = o.close_gap;
  for (const std::string& name : fillers) {
    t0 = std::chrono::steady_clock::now();
    RgbdMpiOptions m = mo;
    const bool legacy = name == "mpi";
    if (legacy) {
      m.background_band = BackgroundBandFor(views.source.fx, cv::norm(views.motion.t), sd.p_min, sd.p_max,
                                            scene.image.cols, scene.image.rows);
      m.close_gap = 0;
    }
    const Mpi mpi = BuildRgbdMpi(scene.image, sd.disparity, sd.p_min, sd.p_max, m);
    TargetView t = RenderTarget(mpi, views);
    if (!legacy) {
      CrackClosingOptions cc;
      cc.radius = o.crack_radius;
      cc.max_disparity_gap = o.close_gap * (sd.p_max - sd.p_min) / (o.planes - 1);
      cc.covered = o.hole_coverage;
      CloseCracks(t, cc);
    }
    cv::Mat1b fill = t.coverage < o.hole_coverage;
    fill /= 255;
    cv::Mat1f depth = t.depth.clone();
    depth.setTo(0, fill);
    const cv::Mat1b outside = OutOfFrameFill(views, fill, depth, scene.image.cols, scene.image.rows);
    const std::unique_ptr<Inpainter> filler = MakeInpainter(legacy ? "pullpush" : name);
    const cv::Mat3b img = filler->FillRegions({TargetImage(t), fill, depth, outside});
    row("mpi+" + name, img, MsSince(t0), cv::countNonZero(fill) / double(fill.total()));
  }
  if (regions_out) *regions_out = r;
  return report;
}

nlohmann::json RealismReport::Json() const {
  auto region = [](const RegionScore& s) {
    auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
    return nlohmann::json{{"pixels", s.pixels}, {"psnr", num(s.psnr)}, {"ssim", num(s.ssim)}};
  };
  nlohmann::json rows = nlohmann::json::array();
  for (const RealismRow& r : this->rows)
    rows.push_back({{"method", r.method},
                    {"covered", region(r.covered)},
                    {"disoccluded", region(r.disoccluded)},
                    {"out_of_frame", region(r.out_of_frame)},
                    {"ms", r.ms},
                    {"filled_fraction", r.filled_fraction}});
  return {{"source", source}, {"width", width}, {"height", height}, {"rows", rows}};
}

std::string RealismReport::Table() const {
  std::ostringstream s;
  char line[256];
  const RealismRow& b = rows.front();
  std::snprintf(line, sizeof line, "%s (%dx%d): covered %ld px, disoccluded %ld px, out of frame %ld px\n", source.c_str(),
                width, height, b.covered.pixels, b.disoccluded.pixels, b.out_of_frame.pixels);
  s << line;
  std::snprintf(line, sizeof line, "%-24s %15s %15s %15s %9s %8s\n", "method", "covered", "disoccluded", "out-of-frame",
                "ms", "filled%");
  s << line;
  std::snprintf(line, sizeof line, "%-24s %15s %15s %15s\n", "", "PSNR / SSIM", "PSNR / SSIM", "PSNR / SSIM");
  s << line;
  for (const RealismRow& r : rows) {
    auto cell = [](const RegionScore& x) {
      char c[32];
      std::snprintf(c, sizeof c, "%6.2f / %.3f", x.psnr, x.ssim);
      return std::string(c);
    };
    std::snprintf(line, sizeof line, "%-24s %15s %15s %15s %9.1f %8.2f\n", r.method.c_str(), cell(r.covered).c_str(),
                  cell(r.disoccluded).c_str(), cell(r.out_of_frame).c_str(), r.ms, 100 * r.filled_fraction);
    s << line;
  }
  return s.str();
}

}  // namespace fa
