#include "flowanything/train/flow_datasets.h"

#include <cmath>

#include "flowanything/io/file_ref.h"
#include "flowanything/train/sample_files.h"
#include "flowanything/util/error.h"

namespace fa::train {
namespace {

std::string SizeText(const cv::Size& s) { return std::to_string(s.width) + "x" + std::to_string(s.height); }

}  // namespace

RawSample LoadRawSample(const SampleRef& ref) {
  RawSample r;
  r.sparse = ref.sparse;
  r.img1 = LoadImageRgb(ref.img1);
  r.img2 = LoadImageRgb(ref.img2);
  const cv::Size size = r.img1.size();
  if (r.img2.size() != size)
    throw FileError(ref.img2.Describe(), "is " + SizeText(r.img2.size()) + " but " + ref.img1.Describe() + " is " + SizeText(size));
  FlowField f = ReadFlowRef(ref.flow);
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
    mask = ReadMaskRef(ref.valid);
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
