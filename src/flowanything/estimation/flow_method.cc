#include "flowanything/estimation/flow_method.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "flowanything/estimation/cv_flow.h"
#include "flowanything/estimation/flow_network.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

const std::vector<std::string>& ClassicalNames() {
  static const std::vector<std::string> n = {"dis-ultrafast", "dis-fast", "dis-medium", "farneback", "deepflow"};
  return n;
}
const std::vector<std::string>& NetworkNames() {
  static const std::vector<std::string> n = {"raft", "raft-small", "sea-raft-s", "sea-raft-m", "sea-raft-l", "flowformer++"};
  return n;
}
bool IsIn(const std::vector<std::string>& v, const std::string& s) { return std::find(v.begin(), v.end(), s) != v.end(); }
bool IsNetwork(const std::string& model) { return IsIn(NetworkNames(), model) || model.ends_with(".json"); }

void CheckPair(const cv::Mat3b& a, const cv::Mat3b& b) {
  if (a.empty() || b.empty()) throw Error("flow: empty image");
  if (a.size() != b.size())
    throw Error("flow: the images differ in size (" + std::to_string(a.cols) + "x" + std::to_string(a.rows) + " and " +
                std::to_string(b.cols) + "x" + std::to_string(b.rows) + ")");
}

class ClassicalMethod : public FlowMethod {
 public:
  explicit ClassicalMethod(std::string name) : name_(std::move(name)) {}
  FlowEstimate Estimate(const cv::Mat3b& img1, const cv::Mat3b& img2) const override {
    CheckPair(img1, img2);
    cv::Mat1b g1, g2;
    cv::cvtColor(img1, g1, cv::COLOR_BGR2GRAY);
    cv::cvtColor(img2, g2, cv::COLOR_BGR2GRAY);
    cv::Mat flow;
    if (name_.starts_with("dis-")) {
      const int preset = name_ == "dis-ultrafast" ? cv::DISOpticalFlow::PRESET_ULTRAFAST
                         : name_ == "dis-fast"    ? cv::DISOpticalFlow::PRESET_FAST
                                                  : cv::DISOpticalFlow::PRESET_MEDIUM;
      cv::DISOpticalFlow::create(preset)->calc(g1, g2, flow);
    } else if (name_ == "farneback") {
      // OpenCV's documented example parameters.
      cv::calcOpticalFlowFarneback(g1, g2, flow, 0.5, 5, 15, 3, 5, 1.2, 0);
    } else {
      std::string why, error;
      const CvFlowPluginApi* api = CvFlowPlugin(&why);
      if (!api) throw OptionError("model", " deepflow: needs OpenCV's optflow through " + why);
      if (!api->deepflow(g1, g2, &flow, &error)) throw Error("deepflow failed (" + FirstLine(error) + ")");
    }
    FlowEstimate e;
    e.flow = flow;
    return e;
  }
  std::string name() const override { return name_; }
  bool is_network() const override { return false; }

 private:
  std::string name_;
};

class NetworkMethod : public FlowMethod {
 public:
  explicit NetworkMethod(const FlowMethodOptions& o) {
    std::string why;
    const FlowNetworkPluginApi* api = FlowNetworkPlugin(&why);
    if (!api) throw OptionError("model", " " + o.model + ": flow networks need " + why);
    FlowNetworkOptions n;
    n.model = o.model;
    n.weights = o.weights;
    n.iters = o.iters;
    n.threads = o.threads;
    n.on_demand_corr = o.on_demand_corr;
    n.kitti_padding = o.kitti_padding;
    n.exact = o.exact;
    n.scale = o.scale;
    n.tile_h = o.tile_h;
    n.tile_w = o.tile_w;
    n.device = o.device;
    net_ = api->make_flow_network(n);
  }
  FlowEstimate Estimate(const cv::Mat3b& img1, const cv::Mat3b& img2) const override {
    CheckPair(img1, img2);
    FlowEstimate e;
    net_->Estimate(img1, img2, &e.flow, &e.info);
    return e;
  }
  std::string name() const override { return net_->name(); }
  bool is_network() const override { return true; }

 private:
  std::unique_ptr<FlowNetwork> net_;
};

}  // namespace

void FlowMethodOptions::Check() const {
  if (!IsIn(ClassicalNames(), model) && !IsNetwork(model)) {
    std::string names;
    for (const std::string& n : FlowMethodNames()) names += (names.empty() ? "" : ", ") + n;
    throw OptionError("model", ": unknown model '" + model + "' (" + names + ", or a SEA-RAFT config .json)");
  }
  if (IsNetwork(model) && weights.empty() && !random_weights) throw OptionError("weights", ": " + model + " needs a checkpoint (.pth or .safetensors)");
  if (iters < 0) throw OptionError("iters", ": must be >= 0 (0: the model's default), got " + std::to_string(iters));
  if (scale && (*scale < -3 || *scale > 2)) throw OptionError("scale", ": must be in -3..2, got " + std::to_string(*scale));
  if (threads < 1) throw OptionError("threads", ": must be >= 1, got " + std::to_string(threads));
  const bool cuda_n = device.size() > 5 && device.compare(0, 5, "cuda:") == 0 && device.size() < 9 &&
                      std::all_of(device.begin() + 5, device.end(), [](unsigned char c) { return std::isdigit(c); });
  if (device != "cpu" && device != "cuda" && device != "auto" && !cuda_n)
    throw OptionError("device", ": '" + device + "' is not cpu, cuda, cuda:N or auto");
  if (device != "cpu" && !IsNetwork(model)) throw OptionError("device", ": " + model + " runs on the CPU only");
  if (tile_h != 0 || tile_w != 0) {
    if (!IsNetwork(model)) throw OptionError("tile", ": tiled inference is for networks, not " + model);
    const int least = model == "flowformer++" ? 32 : 128;  // the models' own minimum input sides
    if (tile_h < least || tile_w < least || tile_h % 8 || tile_w % 8 || tile_h > 8192 || tile_w > 8192)
      throw OptionError("tile", ": " + model + " tiles must be multiples of 8 in " + std::to_string(least) + "..8192, got " +
                                    std::to_string(tile_h) + "x" + std::to_string(tile_w));
    if (scale) throw OptionError("tile", ": tiles run at full resolution; drop " + FieldRef("scale"));
  }
}

EvalProtocol OfficialEvalProtocol(const std::string& model, const std::string& benchmark) {
  EvalProtocol p;
  const bool sintel = benchmark == "sintel", kitti = benchmark == "kitti";
  if (model == "raft" || model == "raft-small") {
    if (sintel) p.iters = 32;
    if (kitti) {
      p.iters = 24;
      p.kitti_padding = true;
    }
  } else if (model == "sea-raft-s" || model == "sea-raft-m" || model == "sea-raft-l") {  // not a config .json
    if (sintel || kitti) p.scale = 0;
  } else if (model == "flowformer++") {
    if (sintel) p.tile_h = 432, p.tile_w = 960;
    if (kitti) p.tile_h = 376, p.tile_w = 720;
  }
  return p;
}

std::vector<std::string> FlowMethodNames() {
  std::vector<std::string> v = NetworkNames();
  v.insert(v.end(), ClassicalNames().begin(), ClassicalNames().end());
  return v;
}

std::unique_ptr<FlowMethod> MakeFlowMethod(const FlowMethodOptions& o) {
  o.Check();
  if (IsNetwork(o.model)) return std::make_unique<NetworkMethod>(o);
  return std::make_unique<ClassicalMethod>(o.model);
}

cv::Mat1f UncertaintyFromInfo(const cv::Mat4f& info) {
  cv::Mat1f u(info.size());
  for (int y = 0; y < info.rows; ++y)
    for (int x = 0; x < info.cols; ++x) {
      const cv::Vec4f p = info(y, x);
      // Softmax weights of the two components; scales b0 = exp(clamp(beta0, 0, 10)), b1 = 1. The
      // expected |error| of a Laplace with scale b is b; info holds one set for both components.
      const float m = std::max(p[0], p[1]);
      const float e0 = std::exp(p[0] - m), e1 = std::exp(p[1] - m);
      const float b0 = std::exp(std::clamp(p[2], 0.f, 10.f)), b1 = 1.f;
      u(y, x) = (e0 * b0 + e1 * b1) / (e0 + e1);
    }
  return u;
}

cv::Mat1b ForwardBackwardOcclusion(const cv::Mat2f& f, const cv::Mat2f& b, double alpha, double beta) {
  cv::Mat1b occ(f.size(), uchar(0));
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) {
      const cv::Vec2f v = f(y, x);
      const float tx = x + v[0], ty = y + v[1];
      if (!(tx >= 0 && ty >= 0 && tx <= f.cols - 1 && ty <= f.rows - 1)) {
        occ(y, x) = 1;
        continue;
      }
      // Bilinear backward flow at the target.
      const int x0 = std::min(static_cast<int>(tx), f.cols - 2 < 0 ? 0 : f.cols - 2);
      const int y0 = std::min(static_cast<int>(ty), f.rows - 2 < 0 ? 0 : f.rows - 2);
      const int x1 = std::min(x0 + 1, f.cols - 1), y1 = std::min(y0 + 1, f.rows - 1);
      const float ax = tx - x0, ay = ty - y0;
      const cv::Vec2f w = (1 - ay) * ((1 - ax) * b(y0, x0) + ax * b(y0, x1)) + ay * ((1 - ax) * b(y1, x0) + ax * b(y1, x1));
      const double dx = v[0] + w[0], dy = v[1] + w[1];
      const double mag = v.dot(v) + w.dot(w);
      occ(y, x) = dx * dx + dy * dy > alpha * mag + beta;
    }
  return occ;
}

}  // namespace fa
