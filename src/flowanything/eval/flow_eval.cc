#include "flowanything/eval/flow_eval.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>

#include "flowanything/io/file_ref.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"
#include "flowanything/util/path.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

// Relative path without extension -> file, over a folder tree.
std::map<std::string, std::string> ListByStem(const std::string& dir, bool (*accept)(const std::string&)) {
  std::map<std::string, std::string> out;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, fs::directory_options::skip_permission_denied, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    const std::string path = it->path().string();
    if (!accept(path)) continue;
    fs::path rel = fs::relative(it->path(), dir, ec);
    const std::string key = rel.replace_extension().generic_string();
    auto [pos, inserted] = out.emplace(key, path);
    if (!inserted) throw FileError(path, "two files in " + dir + " have the name " + key + " (besides " + pos->second + ")");
  }
  if (ec) throw FileError(dir, "cannot list folder (" + ec.message() + ")");
  return out;
}

void CheckSize(const std::string& path, const cv::Size& got, const std::string& against, const cv::Size& want) {
  if (got != want)
    throw FileError(path, "is " + std::to_string(got.width) + "x" + std::to_string(got.height) + " but " + against + " is " +
                              std::to_string(want.width) + "x" + std::to_string(want.height));
}

nlohmann::json Pair(const Averaged& a) { return {{"pooled", a.pooled}, {"per_image", a.per_image}}; }

nlohmann::json SetJson(const SetMetrics& s) {
  return {{"pixels", s.pixels},     {"images", s.images_counted}, {"epe", Pair(s.epe)}, {"fl_all", Pair(s.fl_all)},
          {"px1", Pair(s.px1)},     {"px3", Pair(s.px3)},         {"px5", Pair(s.px5)}};
}

nlohmann::json ImageJson(const FlowCounts& c) {
  const ImageMetrics m = MeansOf(c);
  return {{"pixels", m.pixels}, {"epe", m.epe}, {"fl_all", m.fl_all}, {"px1", m.px1}, {"px3", m.px3}, {"px5", m.px5}};
}

std::string Num(double v, int decimals) {
  if (std::isnan(v)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

}  // namespace

std::vector<EvalItem> MatchEvalInputs(const std::string& pred, const std::string& gt, const std::string& valid,
                                      const std::string& occ, int* unmatched_pred) {
  std::error_code ec;
  if (unmatched_pred) *unmatched_pred = 0;
  if (!fs::exists(gt, ec)) throw FileError(gt, "no such file or folder");
  if (!fs::exists(pred, ec)) throw FileError(pred, "no such file or folder");
  const bool gt_dir = fs::is_directory(gt, ec), pred_dir = fs::is_directory(pred, ec);
  if (gt_dir != pred_dir)
    throw FileError(pred_dir ? pred : gt, "is a folder but " + (pred_dir ? gt : pred) + " is a file: give two files or two folders");
  for (const std::string* m : {&valid, &occ})
    if (!m->empty()) {
      if (!fs::exists(*m, ec)) throw FileError(*m, "no such file or folder");
      if (fs::is_directory(*m, ec) != gt_dir)
        throw FileError(*m, gt_dir ? "must be a folder of masks, as " + FieldRef("gt") + " is a folder" : "must be one mask file, as " + FieldRef("gt") + " is a file");
    }
  if (!gt_dir)
    return {{fs::path(gt).filename().string(), FileRef::File(pred), FileRef::File(gt), FileRef::File(valid), FileRef::File(occ), {}}};

  const auto gts = ListByStem(gt, &IsFlowFileName);
  const auto preds = ListByStem(pred, &IsFlowFileName);
  if (gts.empty()) throw FileError(gt, "no flow files (.flo, .png, .pfm, .npy, .flo5) in this folder");
  std::map<std::string, std::string> valids, occs;
  if (!valid.empty()) valids = ListByStem(valid, &IsImagePath);
  if (!occ.empty()) occs = ListByStem(occ, &IsImagePath);
  std::vector<EvalItem> items;
  for (const auto& [key, gt_path] : gts) {
    EvalItem it;
    it.name = key;
    it.gt = FileRef::File(gt_path);
    const auto p = preds.find(key);
    if (p == preds.end()) throw FileError(gt_path, "no prediction named " + key + ".* in " + pred);
    it.pred = FileRef::File(p->second);
    if (!valid.empty()) {
      const auto v = valids.find(key);
      if (v == valids.end()) throw FileError(gt_path, "no valid mask named " + key + ".* in " + valid);
      it.valid = FileRef::File(v->second);
    }
    if (!occ.empty()) {
      const auto o = occs.find(key);
      if (o == occs.end()) throw FileError(gt_path, "no occlusion mask named " + key + ".* in " + occ);
      it.occ = FileRef::File(o->second);
    }
    items.push_back(std::move(it));
  }
  if (unmatched_pred)
    for (const auto& [key, path] : preds) *unmatched_pred += gts.count(key) == 0;
  return items;
}

EvalImage EvaluateItem(const EvalItem& item) {
  const FlowField gt = ReadFlowRef(item.gt);
  const FlowField pred = ReadFlowRef(item.pred);
  const std::string truth = "the ground truth " + item.gt.Describe();
  CheckSize(item.pred.Describe(), pred.flow.size(), truth, gt.flow.size());
  cv::Mat1b mask = gt.valid.clone();
  if (!item.valid.empty()) {
    const cv::Mat1b v = ReadMaskRef(item.valid);
    CheckSize(item.valid.Describe(), v.size(), truth, gt.flow.size());
    mask &= v;
  }
  const cv::Mat1b missing = mask & (pred.valid == 0);
  if (const int n = cv::countNonZero(missing); n > 0)
    throw FileError(item.pred.Describe(), "prediction has no flow (unknown or not finite) at " + std::to_string(n) + " of the " +
                                              std::to_string(cv::countNonZero(mask)) + " evaluated pixels");
  EvalImage r;
  r.item = item;
  r.all = CountFlowErrors(pred.flow, gt.flow, mask);
  cv::Mat1b o;
  if (!item.occ.empty()) {
    o = ReadMaskRef(item.occ);
    CheckSize(item.occ.Describe(), o.size(), truth, gt.flow.size());
  } else if (!item.noc.empty()) {  // KITTI: occluded = valid in flow_occ but not in flow_noc
    const FlowField noc = ReadFlowRef(item.noc);
    CheckSize(item.noc.Describe(), noc.flow.size(), truth, gt.flow.size());
    o = gt.valid & (noc.valid == 0);
  }
  if (!o.empty()) {
    r.noc = CountFlowErrors(pred.flow, gt.flow, mask & (o == 0));
    r.occ = CountFlowErrors(pred.flow, gt.flow, mask & o);
  }
  return r;
}

EvalResult Evaluate(const std::vector<EvalItem>& items) {
  // The noc / occ figures pool every image or none: a set where only some images have an
  // occlusion mask (a partial flow_noc or occlusions folder) would report them over a subset.
  const auto has_mask = [](const EvalItem& it) { return !it.occ.empty() || !it.noc.empty(); };
  for (const EvalItem& it : items) {
    if (has_mask(it) != has_mask(items.front())) {
      const EvalItem& lacking = has_mask(it) ? items.front() : it;
      throw FileError(lacking.gt.Describe(), "has no occlusion mask (occ, or KITTI flow_noc) where other images of "
                                             "the set have one: give every image one, or none");
    }
  }
  EvalResult r;
  r.images.resize(items.size());
  ParallelFor(static_cast<int>(items.size()), 1, [&](int b, int e) {
    for (int i = b; i < e; ++i) r.images[i] = EvaluateItem(items[i]);
  });
  r.has_occ = !items.empty() && has_mask(items.front());
  std::vector<FlowCounts> all, noc, occ;
  for (const EvalImage& im : r.images) {
    all.push_back(im.all);
    noc.push_back(im.noc);
    occ.push_back(im.occ);
  }
  r.all = Summarise(all);
  if (r.has_occ) {
    r.noc = Summarise(noc);
    r.occ = Summarise(occ);
  }
  return r;
}

nlohmann::json EvalJson(const EvalResult& r) {
  nlohmann::json j = SetJson(r.all);
  j["images"] = r.all.images;
  j["images_with_pixels"] = r.all.images_counted;
  j["regions"] = {{"all", SetJson(r.all)}};
  if (r.has_occ) {
    j["regions"]["noc"] = SetJson(r.noc);
    j["regions"]["occ"] = SetJson(r.occ);
  }
  nlohmann::json per = nlohmann::json::array();
  for (const EvalImage& im : r.images) {
    nlohmann::json e = ImageJson(im.all);
    e["name"] = im.item.name;
    e["pred"] = im.item.pred.Describe();
    e["gt"] = im.item.gt.Describe();
    if (r.has_occ) {
      e["noc"] = ImageJson(im.noc);
      e["occ"] = ImageJson(im.occ);
    }
    per.push_back(e);
  }
  j["per_image"] = per;
  j["conventions"] = {
      {"epe", "mean end-point error ||F_pred - F_gt||_2 in pixels"},
      {"fl_all", "percent of pixels with epe > 3 px and epe > 5 % of ||F_gt|| (KITTI outliers)"},
      {"px1", "percent of pixels with epe >= 1 px"},
      {"px3", "percent of pixels with epe >= 3 px"},
      {"px5", "percent of pixels with epe >= 5 px"},
      {"pooled", "over all evaluated pixels of the whole set (KITTI devkit)"},
      {"per_image", "mean over images of each image's mean (RAFT's KITTI EPE; SEA-RAFT's Sintel / Spring)"},
      {"noc", "evaluated pixels where the occlusion mask is zero"},
      {"occ", "evaluated pixels where the occlusion mask is non-zero"},
  };
  return j;
}

std::string EvalTable(const EvalResult& r, bool per_image_rows) {
  std::ostringstream o;
  char line[256];
  o << r.all.images << " image(s), " << r.all.pixels << " evaluated pixels\n\n";
  std::snprintf(line, sizeof line, "%-8s %-12s %12s %12s\n", "region", "metric", "pooled", "per-image");
  o << line;
  auto block = [&](const char* name, const SetMetrics& s) {
    const std::pair<const char*, const Averaged*> rows[] = {
        {"EPE (px)", &s.epe}, {"Fl-all (%)", &s.fl_all}, {"1px (%)", &s.px1}, {"3px (%)", &s.px3}, {"5px (%)", &s.px5}};
    bool first = true;
    for (const auto& [label, v] : rows) {
      std::snprintf(line, sizeof line, "%-8s %-12s %12s %12s\n", first ? name : "", label, Num(v->pooled, 3).c_str(),
                    Num(v->per_image, 3).c_str());
      o << line;
      first = false;
    }
  };
  block("all", r.all);
  if (r.has_occ) {
    block("noc", r.noc);
    block("occ", r.occ);
  }
  o << "\npooled: over all evaluated pixels of the set (KITTI devkit); per-image: mean over images of each\n"
       "image's mean (RAFT's KITTI EPE). Fl: epe > 3 px and > 5 % of |F_gt|; Npx: epe >= N px.\n";
  if (per_image_rows) {
    std::snprintf(line, sizeof line, "\n%-40s %10s %9s %9s %9s %9s %9s\n", "image", "pixels", "EPE", "Fl-all%", "1px%",
                  "3px%", "5px%");
    o << line;
    for (const EvalImage& im : r.images) {
      const ImageMetrics m = MeansOf(im.all);
      std::snprintf(line, sizeof line, "%-40s %10ld %9s %9s %9s %9s %9s\n", im.item.name.c_str(), m.pixels,
                    Num(m.epe, 3).c_str(), Num(m.fl_all, 2).c_str(), Num(m.px1, 2).c_str(), Num(m.px3, 2).c_str(),
                    Num(m.px5, 2).c_str());
      o << line;
    }
  }
  return o.str();
}

}  // namespace fa
