#pragma once
// The training datasets as users download them, listed as samples and loaded one at a time. Torch-
// free; the trainer (plugin) and the tests use it. Every reader follows the official RAFT /
// SEA-RAFT loaders (../shared/TRAINING.md §1.6-1.8, §2.6): which pairs, which flow, which valid.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowanything/train/data_spec.h"

namespace fa::train {

// Where one sample's files are. A webdataset member is "TAR_PATH" plus the member's byte range.
struct FileRef {
  std::string path;         // file on disk (or the tar holding the member)
  int64_t offset = -1;      // >= 0: a member of the tar at `path`, bytes [offset, offset + size)
  int64_t size = 0;
  std::string member;       // the member name (for messages and the decoder's format)
  bool empty() const { return path.empty(); }
  std::string Describe() const;  // "path" or "path:member"
};

struct SampleRef {
  std::string name;     // e.g. "sintel/clean/alley_1/frame_0001" (logs)
  std::string dataset;  // the spec item's kind
  FileRef img1, img2, flow, valid;  // valid: optional mask file (generated datasets)
  bool sparse = false;  // KITTI / HD1K: valid comes from the flow file; sparse augmentation
  bool reverse_flow_file = false;  // reserved
  int subsample = 1;    // Spring: GT at 2x resolution, keep [::2, ::2]
};

// The samples of one spec item, in the official order (sorted), without the weight applied.
// Throws fa::Error naming the folder when it holds no samples of that kind. Warnings for the user
// (e.g. FlyingChairs without its split file) are appended to *notes when given.
std::vector<SampleRef> ListSamples(const DataSpecItem& item, std::vector<std::string>* notes = nullptr);

// A decoded sample before augmentation: RGB uint8 images of one size, flow (u, v) in pixels, valid
// 0/1 (dense rule for dense GT: |u| < 1000 and |v| < 1000, and NaN/inf invalid; sparse: from the file).
struct RawSample {
  cv::Mat3b img1, img2;  // RGB (not BGR); grey images tiled to 3 channels, alpha dropped
  cv::Mat2f flow;
  cv::Mat1f valid;
  bool sparse = false;
};
// Reads and checks one sample; throws fa::Error naming the file for anything unreadable or of the
// wrong size. Never reads past the size caps of io/file.h.
RawSample LoadRawSample(const SampleRef& ref);

}  // namespace fa::train
