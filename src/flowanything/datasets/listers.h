#pragma once
// The per-kind listers behind ListSamples (list_samples.h), one file each, following the official
// loaders (RAFT / SEA-RAFT core/datasets.py; Middlebury and our generated datasets for evaluation).
// Each returns the samples in the official order, with SampleRef::name and id set, and may return
// an empty list (ListSamples then says what it looked for).
#include <string>
#include <vector>

#include "flowanything/datasets/sample_ref.h"

namespace fa {

// FlyingChairs: ROOT = FlyingChairs_release or its data/ folder; sorted NNNNN_flow.flo with
// NNNNN_img1.ppm / NNNNN_img2.ppm. With a split file in data/.. or data/, only its lines == 1 (the
// training split): chairs_split.txt (RAFT's name) or FlyingChairs_train_val.txt (the download's).
// Without one, every pair, and a note for the user in *notes (when given).
std::vector<SampleRef> ListChairs(const std::string& root, std::vector<std::string>* notes = nullptr);
// FlyingThings3D: passes frames_cleanpass and/or frames_finalpass; TRAIN/*/*/left, into_future
// (img i -> i+1, flow i) then into_past (img i+1 -> i, flow i+1), for each pass in turn.
std::vector<SampleRef> ListThings(const std::string& root, bool clean, bool final_pass);
// MPI-Sintel training (ROOT or ROOT/training): per pass (clean first), per scene in sorted order,
// PASS/SCENE/frame_NNNN.png pairs (i, i+1) with flow/SCENE/frame_NNNN.flo and, when present,
// occlusions/SCENE/frame_NNNN.png. A missing flow is a fa::Error naming it.
std::vector<SampleRef> ListSintel(const std::string& root, bool clean, bool final_pass);
// KITTI 2015 (ROOT or ROOT/training): flow_occ/NNNNNN_10.png in sorted order with
// image_2/NNNNNN_10.png and _11.png, and flow_noc/NNNNNN_10.png when present; sparse. A missing
// image is a fa::Error naming it.
std::vector<SampleRef> ListKitti(const std::string& root);
// HD1K: per sequence s = 0, 1, ... until none: hd1k_flow_gt/flow_occ/%06d_*.png and
// hd1k_input/image_2/%06d_*.png, pairs (i, i+1) with flow i for i < #flows - 1; sparse.
std::vector<SampleRef> ListHd1k(const std::string& root);
// Spring (ROOT or ROOT/train): per scene and camera, forward pairs then backward pairs, .flo5 GT
// subsampled by 2.
std::vector<SampleRef> ListSpring(const std::string& root);
// Middlebury (ROOT/other-gt-flow/SCENE/flow10.flo with ROOT/other-data/SCENE/frame10.png and
// frame11.png), scenes in sorted order; a scene without all three files is left out.
std::vector<SampleRef> ListMiddlebury(const std::string& root);
// A dataset made by `flowanything generate` in any layout (its manifest.jsonl, read strictly):
// img1, img2 and flow required, valid and occ when the line names them. Webdataset members are
// indexed in their tars and referred to by byte range, never extracted.
std::vector<SampleRef> ListGenerated(const std::string& root);

}  // namespace fa
