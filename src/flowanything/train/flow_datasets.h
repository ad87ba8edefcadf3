#pragma once
// One training sample loaded, as the official RAFT / SEA-RAFT loaders load it
// (../shared/TRAINING.md §1.6-1.8, §2.6): which flow, which valid. The samples themselves are
// listed by datasets/list_samples.h (ListSamples(kind, root)). Torch-free; the trainer (plugin)
// and the tests use it.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowanything/datasets/list_samples.h"
#include "flowanything/datasets/sample_ref.h"

namespace fa::train {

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
