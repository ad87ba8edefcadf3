#pragma once
// Benchmark folders as users download them, listed as image pairs with their ground truth, for
// `flowanything eval --model`: MPI-Sintel, KITTI 2015, Middlebury and our generated datasets.
#include <string>
#include <vector>

namespace fa {

struct BenchmarkPair {
  std::string name;        // relative name, e.g. "alley_1/frame_0001" (outputs are named after it)
  std::string img1, img2;  // paths
  std::string gt;          // ground-truth flow file
  std::string valid;       // optional mask file (non-zero = evaluate)
  std::string occ;         // optional occlusion mask (non-zero = occluded)
  std::string noc_gt;      // KITTI: flow_noc file (its valid pixels are the non-occluded ones)
};

enum class BenchmarkKind { kSintel, kKitti, kMiddlebury, kGenerated };
BenchmarkKind ParseBenchmarkKind(const std::string& name);  // sintel | kitti | middlebury | generated

// sintel: ROOT/training/PASS/SCENE/frame_NNNN.png, flow/SCENE/frame_NNNN.flo, occlusions/... (pass:
//         clean | final); ROOT may also be the training folder itself.
// kitti:  ROOT/training/image_2/NNNNNN_10.png + _11.png, flow_occ/NNNNNN_10.png, flow_noc/...
// middlebury: ROOT/other-data/SCENE/frame10.png + frame11.png, other-gt-flow/SCENE/flow10.flo
// generated: a dataset made by `flowanything generate` (any layout): img1, img2, flow, valid, occ
//         of each manifest line; the members of webdataset tars are extracted under `scratch`.
// Throws fa::Error naming the folder when it holds no pairs of that layout.
std::vector<BenchmarkPair> ListBenchmark(BenchmarkKind kind, const std::string& root, const std::string& pass = "clean",
                                         const std::string& scratch = "");

}  // namespace fa
