#include "flowanything/train/flow_datasets.h"

#include <cmath>
#include <filesystem>

#include "flowanything/train/dataset_lists.h"
#include "flowanything/train/sample_files.h"
#include "flowanything/util/error.h"

namespace fa::train {
namespace {

std::string SizeText(const cv::Size& s) { return std::to_string(s.width) + "x" + std::to_string(s.height); }

const char* LayoutOf(const std::string& kind) {
  if (kind == "fa" || kind == "generated") return "a dataset made by flowanything generate (manifest.jsonl)";
  if (kind == "chairs") return "FlyingChairs (data/NNNNN_img1.ppm, NNNNN_img2.ppm, NNNNN_flow.flo)";
  if (kind.starts_with("things"))
    return "FlyingThings3D (frames_cleanpass|frames_finalpass/TRAIN/*/*/left/*.png, optical_flow/TRAIN/*/*/into_future|into_past/left/*.pfm)";
  if (kind.starts_with("sintel")) return "MPI-Sintel (training/clean|final/SCENE/frame_NNNN.png, training/flow/SCENE/frame_NNNN.flo)";
  if (kind == "kitti") return "KITTI 2015 (training/image_2/*_10.png, *_11.png, training/flow_occ/*_10.png)";
  if (kind == "hd1k") return "HD1K (hd1k_input/image_2/SSSSSS_NNNN.png, hd1k_flow_gt/flow_occ/SSSSSS_NNNN.png)";
  if (kind == "spring") return "Spring (train/SCENE/frame_left|right/*.png, flow_FW|BW_left|right/*.flo5)";
  return "?";
}

}  // namespace

std::vector<SampleRef> ListSamples(const DataSpecItem& item, std::vector<std::string>* notes) {
  std::error_code ec;
  if (!std::filesystem::is_directory(item.path, ec)) throw FileError(item.path, "not a folder (data kind " + item.kind + ")");
  const std::string& k = item.kind;
  std::vector<SampleRef> v;
  if (k == "fa" || k == "generated") v = ListGenerated(item.path, k);
  else if (k == "chairs") v = ListChairs(item.path, notes);
  else if (k == "things") v = ListThings(item.path, true, true);
  else if (k == "things-clean") v = ListThings(item.path, true, false);
  else if (k == "sintel") v = ListSintel(item.path, true, true);
  else if (k == "sintel-clean") v = ListSintel(item.path, true, false);
  else if (k == "sintel-final") v = ListSintel(item.path, false, true);
  else if (k == "kitti") v = ListKitti(item.path);
  else if (k == "hd1k") v = ListHd1k(item.path);
  else if (k == "spring") v = ListSpring(item.path);
  else throw OptionError("data", ": unknown kind '" + k + "' (" + DataKindList() + ")");
  if (v.empty()) throw FileError(item.path, std::string("holds no samples laid out as ") + LayoutOf(k));
  for (SampleRef& s : v) s.dataset = k;
  return v;
}

RawSample LoadRawSample(const SampleRef& ref) {
  RawSample r;
  r.sparse = ref.sparse;
  r.img1 = LoadImageRgb(ref.img1);
  r.img2 = LoadImageRgb(ref.img2);
  const cv::Size size = r.img1.size();
  if (r.img2.size() != size)
    throw FileError(ref.img2.Describe(), "is " + SizeText(r.img2.size()) + " but " + ref.img1.Describe() + " is " + SizeText(size));
  FlowField f = LoadFlowRef(ref.flow);
  if (ref.subsample > 1) {
    // Spring: GT at twice the image resolution; keep [::s, ::s] as SEA-RAFT does.
    const int s = ref.subsample;
    cv::Mat2f flow((f.flow.rows + s - 1) / s, (f.flow.cols + s - 1) / s);
    cv::Mat1b valid(flow.size());
    for (int y = 0; y < flow.rows; ++y)
      for (int x = 0; x < flow.cols; ++x) {
        flow(y, x) = f.flow(y * s, x * s);
        valid(y, x) = f.valid(y * s, x * s);
      }
    f.flow = flow;
    f.valid = valid;
  }
  if (f.flow.size() != size)
    throw FileError(ref.flow.Describe(), "is " + SizeText(f.flow.size()) + (ref.subsample > 1 ? " after subsampling" : "") +
                                             " but " + ref.img1.Describe() + " is " + SizeText(size));
  cv::Mat1b mask;
  if (!ref.valid.empty()) {
    mask = LoadMaskRef(ref.valid);
    if (mask.size() != size)
      throw FileError(ref.valid.Describe(), "is " + SizeText(mask.size()) + " but " + ref.img1.Describe() + " is " + SizeText(size));
  }
  r.flow = f.flow;
  r.valid.create(size);
  for (int y = 0; y < size.height; ++y) {
    cv::Vec2f* fl = r.flow[y];
    const uchar* known = f.valid[y];
    float* v = r.valid[y];
    for (int x = 0; x < size.width; ++x) {
      const float u = fl[x][0], w = fl[x][1];
      bool ok = known[x] != 0 && (mask.empty() || mask(y, x) != 0);
      // Dense rule (RAFT FlowDataset.__getitem__): |u|, |v| < 1000; NaN / inf invalid (RAFT also
      // marks them invalid; SEA-RAFT would zero them and keep them valid, see TRAINING.md §2.6).
      if (!ref.sparse) ok = ok && std::isfinite(u) && std::isfinite(w) && std::abs(u) < 1000.f && std::abs(w) < 1000.f;
      v[x] = ok ? 1.f : 0.f;
      if (!ok) fl[x] = cv::Vec2f(0.f, 0.f);
    }
  }
  return r;
}

}  // namespace fa::train
