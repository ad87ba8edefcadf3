#pragma once
// Writing samples: every file is encoded in memory first, written under a temporary name and
// renamed into place, and the manifest line is appended last, so a sample is either complete on
// disk or absent.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flowanything/dataset/pair_generator.h"

namespace fa {

enum class FlowFormat { kFlo, kKitti, kBoth };
enum class Layout { kSamples, kFlat };
FlowFormat ParseFlowFormat(const std::string& s);  // flo | kitti | both
Layout ParseLayout(const std::string& s);          // samples | flat

struct WriterOptions {
  FlowFormat format = FlowFormat::kFlo;
  Layout layout = Layout::kSamples;
  bool save_depth = false;
  bool preview = false;  // also a preview.png sheet (img1, img2, flow colour, masks)
};

// What the manifest records about a sample besides its pixels.
struct SampleInfo {
  std::string id;
  std::string source;  // image path as given
  std::string depth_source;
  uint64_t seed = 0;
  int pair_index = 0;
  Intrinsics intrinsics;
  int planes = 0;
  std::string depth_kind;
  double p_min = 0, p_max = 0;
};

class SampleWriter {
 public:
  // Creates `out_dir` if needed and checks it is writable; starts a new manifest.jsonl.
  SampleWriter(std::string out_dir, WriterOptions options);
  // Writes one sample and appends its manifest line; returns that line.
  nlohmann::json Write(const Pair& pair, const SampleInfo& info);
  const std::string& out_dir() const { return out_dir_; }
  static std::string ManifestPath(const std::string& out_dir) { return out_dir + "/manifest.jsonl"; }

 private:
  std::string out_dir_;
  WriterOptions options_;
  cv::Mat cached_img1_;  // the last img1 and its PNG bytes
  std::vector<unsigned char> cached_img1_png_;
};

nlohmann::json MotionJson(const Rigid3& m);
nlohmann::json IntrinsicsJson(const Intrinsics& k);

}  // namespace fa
