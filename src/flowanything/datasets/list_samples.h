#pragma once
// The samples of a flow dataset folder of a given kind, as its official loader lists them: the
// one list behind training (train/training_data.h), the trainer's validation and `flowanything
// eval --model` (datasets/benchmarks.h), so all of them read the same pairs in the same order.
//
// Kinds (train/data_spec.h says which a training mix takes):
//   fa, generated     a dataset made by `flowanything generate`, any layout (tars read in place)
//   chairs            FlyingChairs_release (its train split when the split file is there)
//   things            FlyingThings3D, clean + final passes; things-clean: the clean pass only
//   sintel            MPI-Sintel training, clean + final; sintel-clean, sintel-final: one pass
//   kitti             KITTI 2015 training (sparse)
//   hd1k              HD1K (sparse)
//   spring            Spring train (GT subsampled by 2)
//   middlebury        Middlebury other-data with other-gt-flow (evaluation)
#include <string>
#include <vector>

#include "flowanything/datasets/sample_ref.h"

namespace fa {

// True for the kinds above.
bool IsDatasetKind(const std::string& kind);
// The kinds, "fa, generated, chairs, ...", for messages.
const char* DatasetKindList();
// What a folder of that kind holds, for messages: "KITTI 2015 (training/image_2/*_10.png, ...)".
const char* DatasetLayout(const std::string& kind);

// The samples of folder `root` of kind `kind` in the official order (SampleRef::dataset = kind).
// Throws fa::Error naming the folder when it is not one or holds no samples of that kind, and
// OptionError("data") for an unknown kind. Warnings for the user (FlyingChairs without its split
// file) are appended to *notes when given.
std::vector<SampleRef> ListSamples(const std::string& kind, const std::string& root,
                                   std::vector<std::string>* notes = nullptr);

}  // namespace fa
