#pragma once
// The public benchmark folders as users download them, listed as image pairs with their ground
// truth. The one lister behind evaluation (`flowanything eval --model` and the trainer's
// validation: estimation/benchmarks.h) and training (train/dataset_lists.h), so that both read the
// same pairs in the same order.
#include <string>
#include <vector>

namespace fa {

struct FlowPairFiles {
  std::string scene;  // Sintel: the scene folder ("alley_1"); KITTI: ""
  std::string frame;  // the first frame's stem ("frame_0001", "000000_10")
  std::string img1, img2, flow;  // paths
  std::string occ;    // Sintel: occlusions/SCENE/FRAME.png when present, else ""
  std::string noc;    // KITTI: flow_noc/FRAME.png when present, else ""
};

// MPI-Sintel training (ROOT or ROOT/training), one pass ("clean" or "final"): per scene in sorted
// order, PASS/SCENE/frame_NNNN.png pairs (i, i+1) with flow/SCENE/frame_NNNN.flo. A missing flow is
// a fa::Error naming it.
std::vector<FlowPairFiles> ListSintelPairs(const std::string& root, const std::string& pass);

// KITTI 2015 (ROOT or ROOT/training): flow_occ/NNNNNN_10.png in sorted order with
// image_2/NNNNNN_10.png and _11.png. A missing image is a fa::Error naming it.
std::vector<FlowPairFiles> ListKittiPairs(const std::string& root);

}  // namespace fa
