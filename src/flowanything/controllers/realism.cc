#include "flowanything/controllers/realism.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "flowanything/depth/scene_depth.h"
#include "flowanything/generator/pair_generator.h"
#include "flowanything/render/fill_mask.h"
#include "flowanything/eval/agreement.h"
#include "flowanything/inpaint/inpainter.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/mpi/rgbd_mpi.h"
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

cv::Mat1d SsimMap(const cv::Mat3b& a, const cv::Mat3b& b) {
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
  cv::Mat1d out(a.size());
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      const cv::Vec3d v = map.at<cv::Vec3d>(y, x);
      out(y, x) = (v[0] + v[1] + v[2]) / 3;
    }
  return out;
}

double MaskedSsim(const cv::Mat3b& a, const cv::Mat3b& b, const cv::Mat1b& mask) {
  if (cv::countNonZero(mask) == 0) return Nan();
  return cv::mean(SsimMap(a, b), mask)[0];
}

void RealismOptions::Check() const {
  if (planes < 2 || planes > 1024) throw Error("realism: planes must be in 2..1024");
  if (close_gap < 0) throw Error("realism: close_gap must be >= 0");
  if (!(hole_coverage > 0 && hole_coverage <= 1)) throw Error("realism: hole_coverage must be in (0, 1]");
  if (edge_band < 0 || edge_band > 16) throw Error("realism: edge_band must be in 0..16 px");
  if (!(hidden_depth_tolerance >= 0 && hidden_depth_tolerance < 1)) throw Error("realism: hidden_depth_tolerance must be in [0, 1)");
}

const char* RealismRegionName(int region) {
  static const char* names[kRegionCount] = {"covered", "stretched", "revealed", "missing_depth", "out_of_frame", "edge"};
  return region >= 0 && region < kRegionCount ? names[region] : "?";
}

double RegionScore::Psnr() const {
  if (pixels == 0) return Nan();
  const double mse = sse / (3.0 * pixels);
  return mse > 0 ? 10 * std::log10(255.0 * 255.0 / mse) : std::numeric_limits<double>::infinity();
}
double RegionScore::Ssim() const { return pixels ? ssim_sum / pixels : Nan(); }
double RegionScore::MarkedFraction() const { return pixels && marked >= 0 ? static_cast<double>(marked) / pixels : Nan(); }
void RegionScore::Add(const RegionScore& o) {
  pixels += o.pixels, sse += o.sse, ssim_sum += o.ssim_sum;
  marked = marked < 0 || o.marked < 0 ? -1 : marked + o.marked;
}
double RealismRow::Precision() const {
  return marked > 0 ? 1.0 - static_cast<double>(marked_covered) / marked : Nan();
}

RealismScene StereoScene(const StereoPair& pair) {
  return {pair.dir, pair.left, pair.right, StereoDepth(pair), cv::Mat1f(), StereoViews(pair)};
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

namespace {

std::string FrameFile(const std::string& dir, int frame, const char* what) {
  char name[64];
  std::snprintf(name, sizeof name, "/frame-%06d.%s", frame, what);
  return dir + name;
}

cv::Matx44d ReadMatrixFile(const std::string& path, int rows) {
  std::ifstream f(path);
  if (!f) throw FileError(path, "missing or unreadable");
  cv::Matx44d m = cv::Matx44d::eye();
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < (rows == 3 ? 3 : 4); ++c)
      if (!(f >> m(r, c)) || !std::isfinite(m(r, c)))
        throw FileError(path, "expected a " + std::to_string(rows) + "x" + std::to_string(rows == 3 ? 3 : 4) + " matrix of numbers");
  return m;
}

}  // namespace

RgbdSequence ReadRgbdSequence(const std::string& dir) {
  if (!fs::is_directory(dir)) throw FileError(dir, "sequence folder does not exist");
  RgbdSequence s;
  s.dir = dir;
  const cv::Matx44d k = ReadMatrixFile(dir + "/camera-intrinsics.txt", 3);
  s.k = {k(0, 0), k(1, 1), k(0, 2), k(1, 2)};
  if (!(s.k.fx > 0 && s.k.fy > 0)) throw FileError(dir + "/camera-intrinsics.txt", "fx and fy must be positive");
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    int frame = 0;
    char tail[32] = {0};
    if (std::sscanf(n.c_str(), "frame-%d.%31s", &frame, tail) == 2 && std::string(tail) == "color.png") s.frames.push_back(frame);
  }
  std::sort(s.frames.begin(), s.frames.end());
  if (s.frames.size() < 2) throw FileError(dir, "fewer than two frame-NNNNNN.color.png frames");
  return s;
}

std::vector<std::pair<int, int>> ParseFramePairs(const std::string& spec, const std::string& field) {
  std::vector<std::pair<int, int>> out;
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, ',')) {
    int a = 0, b = 0;
    char colon = 0, extra = 0;
    if (std::sscanf(item.c_str(), "%d %c %d %c", &a, &colon, &b, &extra) != 3 || colon != ':' || a < 0 || b < 0)
      throw OptionError(field, ": '" + item + "' is not FRAME:FRAME");
    out.emplace_back(a, b);
  }
  if (out.empty()) throw OptionError(field, ": no pairs given");
  return out;
}

std::vector<std::pair<int, int>> PairsWithGap(const RgbdSequence& s, int gap) {
  if (gap < 1) throw OptionError("gap", ": must be at least 1");
  std::vector<std::pair<int, int>> out;
  for (size_t i = 0; i + gap < s.frames.size(); ++i) out.emplace_back(s.frames[i], s.frames[i + gap]);
  if (out.empty()) throw OptionError("gap", ": the sequence has only " + std::to_string(s.frames.size()) + " frames");
  return out;
}

RealismScene SequenceScene(const RgbdSequence& s, int a, int b) {
  for (int f : {a, b})
    if (!std::binary_search(s.frames.begin(), s.frames.end(), f))
      throw FileError(FrameFile(s.dir, f, "color.png"), "no such frame in the sequence");
  RealismScene out;
  out.source = s.dir + " frames " + std::to_string(a) + " -> " + std::to_string(b);
  out.image = ReadPhoto(FrameFile(s.dir, a, "color.png"));
  out.second = ReadPhoto(FrameFile(s.dir, b, "color.png"));
  out.depth = ReadDepthFile(FrameFile(s.dir, a, "depth.png")) * 0.001;
  out.second_depth = ReadDepthFile(FrameFile(s.dir, b, "depth.png")) * 0.001;
  if (out.second.size() != out.image.size()) throw FileError(FrameFile(s.dir, b, "color.png"), "differs in size from frame " + std::to_string(a));
  if (out.depth.size() != out.image.size()) throw FileError(FrameFile(s.dir, a, "depth.png"), "differs in size from its colour frame");
  if (out.second_depth.size() != out.image.size()) throw FileError(FrameFile(s.dir, b, "depth.png"), "differs in size from its colour frame");
  const cv::Matx44d ta = ReadMatrixFile(FrameFile(s.dir, a, "pose.txt"), 4), tb = ReadMatrixFile(FrameFile(s.dir, b, "pose.txt"), 4);
  for (const auto& [t, f] : {std::pair{ta, a}, std::pair{tb, b}}) {
    const cv::Matx33d r(t(0, 0), t(0, 1), t(0, 2), t(1, 0), t(1, 1), t(1, 2), t(2, 0), t(2, 1), t(2, 2));
    if (t(3, 0) != 0 || t(3, 1) != 0 || t(3, 2) != 0 || t(3, 3) != 1 || std::abs(cv::determinant(r) - 1) > 0.05)
      throw FileError(FrameFile(s.dir, f, "pose.txt"), "is not a rigid camera-to-world pose (rotation with determinant 1, last row 0 0 0 1)");
  }
  const cv::Matx44d m = tb.inv() * ta;  // camera a -> world -> camera b
  Rigid3 motion;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) motion.R(r, c) = m(r, c);
    motion.t[r] = m(r, 3);
  }
  out.views = {s.k, s.k, out.image.cols, out.image.rows, motion};
  return out;
}

RealismRegions TrueRegions(const RealismScene& scene, const RealismOptions& o) {
  const ViewPair& v = scene.views;
  const int w = v.target_width, h = v.target_height, sw = scene.image.cols, sh = scene.image.rows;
  RealismRegions r;
  for (cv::Mat1b& m : r.masks) m = cv::Mat1b(h, w, uchar(0));
  if (scene.second_depth.empty()) {
    // Both renderers' depth: unknown values filled from the farthest valid neighbour.
    const SceneDepth sd = MakeSceneDepth(scene.depth, DepthKind::kDepth, 1.0, scene.source);
    cv::Mat1f filled_z;
    cv::divide(1.0, sd.disparity, filled_z);
    const SplatResult splat = ForwardSplat(scene.image, filled_z, v);
    cv::Mat1b covered;
    cv::morphologyEx(splat.hit, covered, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
    RgbdMpiOptions plain;
    plain.planes = o.planes;
    const TargetView t = RenderTarget(BuildRgbdMpi(scene.image, sd.disparity, sd.p_min, sd.p_max, plain), v);
    cv::Mat1f depth = t.depth.clone();
    depth.setTo(0, covered == 0);
    r.masks[kOutOfFrameRegion] = OutOfFrameFill(v, covered == 0, depth, sw, sh);
    r.masks[kCoveredRegion] = covered != 0;
    r.masks[kCoveredRegion] /= 255;
    r.masks[kRevealedRegion] = (covered == 0) & (r.masks[kOutOfFrameRegion] == 0);
    r.masks[kRevealedRegion] /= 255;
    return r;
  }
  // True geometry: X_1 = R^T (z_2 K_2^-1 x - t), projected into the first camera.
  const cv::Matx33d k2inv = v.target.KInv(), k1 = v.source.K(), rt = v.motion.R.t();
  cv::Mat2f xs(h, w, cv::Vec2f(std::numeric_limits<float>::quiet_NaN(), 0.f));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double z2 = scene.second_depth(y, x);
      if (!(z2 > 0) || !std::isfinite(z2)) continue;  // no true geometry: in no region
      const cv::Vec3d p = k1 * (rt * (k2inv * cv::Vec3d(x, y, 1) * z2 - v.motion.t));
      if (!(p[2] > 1e-9)) {
        r.masks[kOutOfFrameRegion](y, x) = 1;
        continue;
      }
      const double u = p[0] / p[2], t = p[1] / p[2];
      if (!(u > -0.5 && t > -0.5 && u < sw - 0.5 && t < sh - 0.5)) {
        r.masks[kOutOfFrameRegion](y, x) = 1;
        continue;
      }
      // Covered, revealed or missing depth at the projected position and 1 px either way.
      auto classify = [&](double uu, double tt) {
        const int xi = std::clamp(static_cast<int>(std::lround(uu)), 0, sw - 1), yi = std::clamp(static_cast<int>(std::lround(tt)), 0, sh - 1);
        const double z1 = scene.depth(yi, xi);
        if (!(z1 > 0) || !std::isfinite(z1)) return kMissingDepthRegion;
        return z1 < p[2] * (1 - o.hidden_depth_tolerance) ? kRevealedRegion : kCoveredRegion;
      };
      const RealismRegion c = classify(u, t);
      bool same = true;
      for (int b = 1; b <= o.edge_band; ++b)
        for (const auto& [du, dt] : {std::pair{b, 0}, std::pair{-b, 0}, std::pair{0, b}, std::pair{0, -b}})
          same = same && classify(u + du, t + dt) == c;
      if (!same) r.masks[kEdgeRegion](y, x) = 1;
      else if (c != kCoveredRegion) r.masks[c](y, x) = 1;
      else xs(y, x) = cv::Vec2f(static_cast<float>(u), static_cast<float>(t));
    }
  const cv::Mat1b stretched = StretchedPixels(xs, cv::Mat1b(), 2.0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (!std::isnan(xs(y, x)[0])) r.masks[stretched(y, x) ? kStretchedRegion : kCoveredRegion](y, x) = 1;
  return r;
}

RealismReport EvaluateStereoRealism(const StereoPair& pair, const std::vector<std::string>& fillers,
                                    const RealismOptions& o, RealismRegions* regions_out) {
  return EvaluateRealism(StereoScene(pair), fillers, o, regions_out);
}

RealismReport EvaluateRealism(const RealismScene& scene, const std::vector<std::string>& fillers,
                              const RealismOptions& o, RealismRegions* regions_out) {
  o.Check();
  const ViewPair views = scene.views;
  RealismReport report;
  report.source = scene.source;
  report.width = scene.image.cols;
  report.height = scene.image.rows;
  report.true_geometry = !scene.second_depth.empty();
  const RealismRegions r = TrueRegions(scene, o);

  auto save = [&](const std::string& name, const cv::Mat& img) {
    if (!o.save_dir.empty()) WritePng(o.save_dir + "/" + name + ".png", img);
  };
  if (!o.save_dir.empty()) {
    fs::create_directories(o.save_dir);
    cv::Mat3b regions(scene.image.size(), cv::Vec3b(0, 0, 0));
    const cv::Scalar colours[kRegionCount] = {{90, 90, 90}, {200, 0, 200}, {0, 200, 255}, {0, 0, 255}, {255, 80, 0}, {0, 160, 0}};
    for (int k = 0; k < kRegionCount; ++k) regions.setTo(colours[k], r.masks[k]);
    save("regions", regions);
    save("second", scene.second);
  }
  auto row = [&](const std::string& name, const cv::Mat3b& img, const cv::Mat1b& fill, double ms) {
    save(name, img);
    if (!fill.empty()) save(name + "-fill", cv::Mat1b(fill * 255));
    RealismRow w;
    w.method = name;
    w.ms = ms;
    w.filled_fraction = cv::countNonZero(fill) / static_cast<double>(fill.total());
    const cv::Mat1d ssim = SsimMap(img, scene.second);
    if (!fill.empty()) w.marked = 0;
    for (int k = 0; k < kRegionCount; ++k) {
      RegionScore& s = w.regions[k];
      const cv::Mat1b& m = r.masks[k];
      s.marked = fill.empty() ? -1 : 0;
      for (int y = 0; y < m.rows; ++y)
        for (int x = 0; x < m.cols; ++x) {
          if (!m(y, x)) continue;
          ++s.pixels;
          for (int c = 0; c < 3; ++c) {
            const double d = static_cast<double>(img(y, x)[c]) - scene.second(y, x)[c];
            s.sse += d * d;
          }
          s.ssim_sum += ssim(y, x);
          if (!fill.empty() && fill(y, x)) ++s.marked;
        }
      if (!fill.empty() && k != kEdgeRegion) w.marked += s.marked;
    }
    w.marked_covered = fill.empty() ? -1 : w.regions[kCoveredRegion].marked;
    report.rows.push_back(w);
  };
  {  // The baseline: a z-buffered forward splat of the pixels with depth (the others are dropped) + Telea.
    const auto t0 = std::chrono::steady_clock::now();
    const SplatResult splat = ForwardSplat(scene.image, scene.depth, views);
    const double ms = MsSince(t0);
    cv::Mat1b fill = splat.hit == 0;
    fill /= 255;
    row("forward-splat+telea", splat.image, fill, ms);
  }
  const SceneDepth depth = MakeSceneDepth(scene.depth, DepthKind::kDepth, 1.0, scene.source);  // once for every filler
  for (const std::string& name : fillers) {
    const auto t0 = std::chrono::steady_clock::now();
    GeneratorOptions g;
    g.planes = o.planes;
    g.close_gap = o.close_gap;
    g.crack_radius = o.crack_radius;
    g.hole_coverage = o.hole_coverage;
    g.inpainter = MakeInpainter(name);
    g.motion = views.motion;
    g.budget.max_fill = 1;
    g.second_intrinsics = views.target;
    const ImageScene s(scene.image, depth, views.source, g);
    const Pair p = s.Render(views.motion);
    const double ms = MsSince(t0);
    if (!o.save_dir.empty()) {
      save("mpi+" + name + "-reasons", cv::Mat1b(p.fill_reasons * 50));
      cv::Mat1w depth_mm;  // the rendered target depth D_t in millimetres (0 in holes, 65535 at or beyond 65.5 m)
      p.depth2.convertTo(depth_mm, CV_16U, 1000.0);
      save("mpi+" + name + "-depth", depth_mm);
    }
    row("mpi+" + name, p.img2, p.hole, ms);
  }
  if (regions_out) *regions_out = r;
  return report;
}

RealismReport PoolReports(const std::vector<RealismReport>& reports, const std::string& source) {
  if (reports.empty()) throw Error("realism: nothing to pool");
  RealismReport out = reports[0];
  out.source = source;
  out.pairs = 0;
  for (size_t i = 0; i < reports.size(); ++i) {
    const RealismReport& r = reports[i];
    if (r.rows.size() != out.rows.size()) throw Error("realism: pooled reports differ in their methods");
    out.pairs += r.pairs;
    out.true_geometry = out.true_geometry && r.true_geometry;
    if (i == 0) continue;
    for (size_t j = 0; j < r.rows.size(); ++j) {
      RealismRow& a = out.rows[j];
      const RealismRow& b = r.rows[j];
      for (int k = 0; k < kRegionCount; ++k) a.regions[k].Add(b.regions[k]);
      a.ms += b.ms;
      a.filled_fraction += b.filled_fraction;
      a.marked = a.marked < 0 || b.marked < 0 ? -1 : a.marked + b.marked;
      a.marked_covered = a.marked_covered < 0 || b.marked_covered < 0 ? -1 : a.marked_covered + b.marked_covered;
    }
  }
  for (RealismRow& a : out.rows) a.ms /= reports.size(), a.filled_fraction /= reports.size();
  return out;
}

nlohmann::json RealismReport::Json() const {
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  nlohmann::json row_list = nlohmann::json::array();
  for (const RealismRow& r : rows) {
    nlohmann::json j{{"method", r.method}, {"ms", r.ms}, {"filled_fraction", r.filled_fraction}};
    for (int k = 0; k < kRegionCount; ++k) {
      const RegionScore& s = r.regions[k];
      j[RealismRegionName(k)] = {{"pixels", s.pixels}, {"psnr", num(s.Psnr())}, {"ssim", num(s.Ssim())}};
      if (s.marked >= 0) j[RealismRegionName(k)]["fill_mask_recall"] = num(s.MarkedFraction());
    }
    if (r.marked >= 0) j["fill_mask_precision"] = num(r.Precision());
    row_list.push_back(j);
  }
  return {{"source", source}, {"width", width}, {"height", height}, {"pairs", pairs},
          {"regions_from", true_geometry ? "true geometry" : "forward splat"}, {"rows", row_list}};
}

std::string RealismReport::Table() const {
  std::ostringstream s;
  char line[512];
  const RealismRow& b = rows.front();
  std::snprintf(line, sizeof line, "%s (%dx%d, %d pair%s, regions from %s):", source.c_str(), width, height, pairs,
                pairs == 1 ? "" : "s", true_geometry ? "true geometry" : "a forward splat");
  s << line;
  for (int k = 0; k < kRegionCount; ++k) s << " " << RealismRegionName(k) << " " << b.regions[k].pixels << " px" << (k + 1 < kRegionCount ? "," : "\n");
  std::snprintf(line, sizeof line, "%-24s", "PSNR / SSIM");
  s << line;
  for (int k = 0; k < kRegionCount; ++k) {
    std::snprintf(line, sizeof line, " %15s", RealismRegionName(k));
    s << line;
  }
  s << "        ms  filled%\n";
  for (const RealismRow& r : rows) {
    std::snprintf(line, sizeof line, "%-24s", r.method.c_str());
    s << line;
    for (int k = 0; k < kRegionCount; ++k) {
      std::snprintf(line, sizeof line, " %6.2f / %.3f", r.regions[k].Psnr(), r.regions[k].Ssim());
      s << line;
    }
    std::snprintf(line, sizeof line, " %9.1f %8.2f\n", r.ms, 100 * r.filled_fraction);
    s << line;
  }
  std::snprintf(line, sizeof line, "%-24s", "fill mask: marked %");
  s << line;
  for (int k = 0; k < kRegionCount; ++k) {
    std::snprintf(line, sizeof line, " %15s", RealismRegionName(k));
    s << line;
  }
  s << "  precision\n";
  for (const RealismRow& r : rows) {
    if (r.marked < 0) continue;
    std::snprintf(line, sizeof line, "%-24s", r.method.c_str());
    s << line;
    for (int k = 0; k < kRegionCount; ++k) {
      std::snprintf(line, sizeof line, " %15.2f", 100 * r.regions[k].MarkedFraction());
      s << line;
    }
    std::snprintf(line, sizeof line, " %10.4f\n", r.Precision());
    s << line;
  }
  return s.str();
}

}  // namespace fa
