// Instance segmentation networks behind InstanceProvider (the object stage's masks).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>

#include <opencv2/imgproc.hpp>

#include "flowanything/models/network_models.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

std::vector<SegPreset> MakeSegPresets() {
  std::vector<SegPreset> p;
  {
    // torchvision Mask R-CNN wrapped by tools/export/export_maskrcnn.py: RGB 0..1 at the photo's size
    // (the model resizes internally); longer side limited to 1333 as torchvision's own max_size.
    SegPreset s;
    s.name = "maskrcnn";
    s.input.fit = InputSpec::Fit::kPad;
    s.input.multiple = 1;
    s.input.max_side = 1333;
    s.input.rgb = true;
    s.input.scale = 1.0 / 255;
    s.summary = "torchvision Mask R-CNN via tools/export/export_maskrcnn.py: RGB 0..1, (masks, scores)";
    p.push_back(s);
  }
  {
    // Mask2Former (Hugging Face) wrapped to (masks, scores): ImageNet-normalised RGB 0..1, padded to 32.
    SegPreset s;
    s.name = "mask2former";
    s.input.fit = InputSpec::Fit::kPad;
    s.input.multiple = 32;
    s.input.max_side = 1024;
    s.input.rgb = true;
    s.input.scale = 1.0 / 255;
    s.input.mean = {0.485, 0.456, 0.406};
    s.input.std = {0.229, 0.224, 0.225};
    s.summary = "Mask2Former wrapped to (masks, scores) or a label image: ImageNet RGB 0..1, padded to 32";
    p.push_back(s);
  }
  {
    // Any model of the contract that takes RGB 0..1 padded to a multiple of 32.
    SegPreset s;
    s.name = "generic";
    s.input.fit = InputSpec::Fit::kPad;
    s.input.multiple = 32;
    s.input.rgb = true;
    s.input.scale = 1.0 / 255;
    s.summary = "any model of the contract: RGB 0..1 padded to 32";
    p.push_back(s);
  }
  return p;
}

int MinAreaPixels(const SegOptions& o, cv::Size size) {
  return std::max(1, static_cast<int>(std::ceil(o.min_area * size.area())));
}

}  // namespace

const std::vector<SegPreset>& SegPresets() {
  static const std::vector<SegPreset> presets = MakeSegPresets();
  return presets;
}

std::string SegPresetNames() {
  std::string s;
  for (const SegPreset& p : SegPresets()) s += (s.empty() ? "" : ", ") + p.name;
  return s;
}

SegPreset FindSegPreset(const std::string& kind) {
  for (const SegPreset& p : SegPresets())
    if (p.name == kind) return p;
  throw OptionError("seg_model_kind", ": unknown kind '" + kind + "' (" + SegPresetNames() + ")");
}

cv::Mat1i InstancesFromMasks(const std::vector<cv::Mat1f>& masks, const std::vector<float>& scores,
                             const SegOptions& o) {
  if (masks.empty()) return {};
  const cv::Size size = masks[0].size();
  std::vector<int> order(masks.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return scores[a] > scores[b]; });
  cv::Mat1i out(size, 0);
  const int min_pixels = MinAreaPixels(o, size);
  int next = 1;
  for (int i : order) {
    if (!(scores[i] >= o.score_threshold)) continue;
    // The pixels this mask gets: inside it and not taken by a better-scoring mask.
    cv::Mat1b take = (masks[i] >= o.mask_threshold) & (out == 0);
    if (cv::countNonZero(take) < min_pixels) continue;
    out.setTo(next++, take);
  }
  return out;
}

cv::Mat1i InstancesFromLabels(const cv::Mat1f& labels, const SegOptions& o) {
  std::map<int, int> area;
  cv::Mat1i ids(labels.size(), 0);
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x) {
      const float v = labels(y, x);
      const int k = std::isfinite(v) && v > 0.5f ? static_cast<int>(std::lround(v)) : 0;
      ids(y, x) = k;
      if (k > 0) ++area[k];
    }
  std::vector<std::pair<int, int>> by_area;  // (area, id)
  const int min_pixels = MinAreaPixels(o, labels.size());
  for (const auto& [k, a] : area)
    if (a >= min_pixels) by_area.push_back({a, k});
  std::stable_sort(by_area.begin(), by_area.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::map<int, int> renumber;
  for (size_t i = 0; i < by_area.size(); ++i) renumber[by_area[i].second] = static_cast<int>(i) + 1;
  for (int& k : ids) {
    const auto it = renumber.find(k);
    k = it == renumber.end() ? 0 : it->second;
  }
  return ids;
}

NetworkSegmenter::NetworkSegmenter(std::shared_ptr<const InferenceEngine> engine, SegPreset preset, SegOptions options)
    : engine_(std::move(engine)), preset_(std::move(preset)), options_(options) {}

std::string NetworkSegmenter::Name() const {
  return preset_.name + ":" + std::filesystem::path(engine_->path()).filename().string();
}

cv::Mat1i NetworkSegmenter::Segment(const cv::Mat3b& image, const std::string&) const {
  const PreparedImage prep = PrepareImage(image, preset_.input);
  const std::vector<Tensor> out = engine_->Run({prep.tensor});
  const std::string& model = engine_->path();
  if (out.empty()) throw FileError(model, "segmentation model returned no tensor");
  if (out.size() == 1) return InstancesFromLabels(MapToSource(PlaneOf(out[0], model, "label image"), prep, true), options_);
  // (masks, scores)
  Tensor masks = out[0];
  const Tensor& scores = out[1];
  if (masks.Dims() == 4 && masks.shape[1] == 1) masks.shape.erase(masks.shape.begin() + 1);  // N x 1 x H x W
  else if (masks.Dims() == 4 && masks.shape[0] == 1) masks.shape.erase(masks.shape.begin());  // 1 x N x H x W
  const int64_t n = masks.Dims() == 3 ? masks.shape[0] : -1;
  if (n < 0 || static_cast<int64_t>(scores.values.size()) != n || (n > 0 && (masks.shape[1] < 1 || masks.shape[2] < 1)))
    throw FileError(model, "segmentation output has shapes " + out[0].ShapeText() + " and " + scores.ShapeText() +
                               ", expected masks N x H x W and scores N");
  const int h = static_cast<int>(masks.shape[1]), w = static_cast<int>(masks.shape[2]);
  std::vector<cv::Mat1f> source_masks;
  for (int64_t i = 0; i < n; ++i) {
    const cv::Mat1f m(h, w, const_cast<float*>(masks.values.data() + i * static_cast<int64_t>(h) * w));
    source_masks.push_back(MapToSource(m, prep));
  }
  if (n == 0) return cv::Mat1i(image.size(), 0);
  return InstancesFromMasks(source_masks, scores.values, options_);
}

}  // namespace fa
