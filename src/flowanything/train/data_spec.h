#pragma once
// The training-data string: several datasets mixed with integer weights, e.g.
//   "fa:out/set*2+kitti:/data/kitti"       our generated dataset twice, KITTI 2015 once
//   "out/set"                              a bare folder is one of our generated datasets
//   "chairs:/d/FlyingChairs_release+things:/d/FlyingThings3D*2+sintel:/d/Sintel*100"
// Items are separated by '+'; each is [KIND:]PATH[*WEIGHT]. A weight repeats the dataset in the
// mix, as the official trainers' `100*sintel_clean` does. Kinds (docs/training.md):
//   fa, generated     a dataset made by `flowanything generate`, any layout (samples, flat,
//                     webdataset tars read in place); valid.png honoured
//   chairs            FlyingChairs_release (data/NNNNN_img1.ppm ...; chairs_split.txt: train split
//                     when present)
//   things            FlyingThings3D (frames_cleanpass + frames_finalpass, optical_flow PFM, TRAIN,
//                     left camera, into_future and into_past); things-clean: clean pass only
//   sintel            MPI-Sintel training, clean + final; sintel-clean, sintel-final: one pass
//   kitti             KITTI 2015 training (image_2, flow_occ; sparse)
//   hd1k              HD1K (hd1k_input/image_2, hd1k_flow_gt/flow_occ; sparse)
//   spring            Spring train (frame_left/right, flow_FW/BW_left/right .flo5; GT subsampled
//                     [::2, ::2] as SEA-RAFT does)
#include <string>
#include <vector>

namespace fa::train {

struct DataSpecItem {
  std::string kind;  // one of the kinds above ("fa" for a bare folder)
  std::string path;
  int weight = 1;    // >= 1
  bool operator==(const DataSpecItem&) const = default;
};

// The kinds are datasets/list_samples.h's (IsDatasetKind, DatasetKindList).

// Throws fa::OptionError("data", ...) naming the item for an unknown kind, an empty path or a bad
// weight. Does not touch the file system.
std::vector<DataSpecItem> ParseDataSpec(const std::string& spec);
// The canonical string of a parsed spec (round trip: ParseDataSpec(FormatDataSpec(x)) == x).
std::string FormatDataSpec(const std::vector<DataSpecItem>& items);

}  // namespace fa::train
