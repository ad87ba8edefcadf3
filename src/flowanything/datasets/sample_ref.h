#pragma once
// One sample of a flow dataset as listed, before anything is read: where its files are (on disk,
// or members of a webdataset tar read in place: io/file_ref.h) and how its ground truth is to be
// taken. The one sample type of training (train/flow_datasets.h), the trainer's validation and
// `flowanything eval --model` (datasets/benchmarks.h).
#include <string>

#include "flowanything/io/file_ref.h"

namespace fa {

struct SampleRef {
  std::string name;     // unique in a training mix, for logs: "sintel/clean/alley_1/frame_0001", "fa/ID"
  std::string id;       // the sample within its folder, what eval names its outputs after: "alley_1/frame_0001", "ID"
  std::string dataset;  // the kind it was listed as (datasets/list_samples.h: "sintel-clean", "kitti", "fa", ...)
  FileRef img1, img2;   // the image pair
  FileRef flow;         // ground-truth flow img1 -> img2
  FileRef valid;        // optional mask (non-zero = use the pixel): generated datasets' valid.png
  FileRef occ;          // optional occlusion mask (non-zero = occluded): Sintel occlusions/, generated occ.png
  FileRef noc;          // optional: KITTI flow_noc (its valid pixels are the non-occluded ones of `flow`)
  bool sparse = false;  // KITTI / HD1K: valid comes from the flow file; sparse augmentation
  int subsample = 1;    // Spring: GT at 2x resolution, keep [::2, ::2]
};

}  // namespace fa
