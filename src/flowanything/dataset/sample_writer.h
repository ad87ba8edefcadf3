#pragma once
// Writing samples: every file is encoded in memory first, written under a temporary name and
// renamed into place, and the manifest line is appended last, so a sample is either complete on
// disk or absent. The webdataset layout hands encoded samples to TarShards instead.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flowanything/dataset/layout.h"
#include "flowanything/dataset/manifest_record.h"
#include "flowanything/dataset/sample.h"
#include "flowanything/geometry/intrinsics.h"

namespace fa {


struct WriterOptions {
  FlowFormat format = FlowFormat::kFlo;
  Layout layout = Layout::kSamples;
  bool save_depth = false;  // also both views' depth (depth1.pfm, depth2.pfm) of each sample
  bool preview = false;  // also a preview.png sheet (img1, img2, flow colour, masks)
  // format and layout known values; throws fa::OptionError("format" / "layout"). SampleWriter calls it.
  void Check() const;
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

struct EncodedFile {
  std::string role, rel_path;  // rel_path: under the output folder, or the member name in a tar
  std::vector<unsigned char> bytes;
};

struct EncodedSample {
  std::string id;
  std::vector<EncodedFile> files;
  nlohmann::json line;  // the manifest line
};

class Manifest;

// One per worker thread (it keeps the last img1's PNG bytes for the next pair of the same image).
class SampleWriter {
 public:
  // Creates `out_dir` if needed and checks it is writable.
  SampleWriter(std::string out_dir, WriterOptions options);
  // img1_png: the source photo's own PNG bytes if it was a plain 8-bit RGB PNG (copied as img1.png).
  EncodedSample Encode(const Pair& pair, const SampleInfo& info,
                       const std::shared_ptr<const std::vector<unsigned char>>& img1_png = nullptr);
  // Writes the files of a samples/flat sample atomically (temporary names, then rename).
  void WriteFiles(const EncodedSample& sample) const;
  // Encode + WriteFiles + append the manifest line (if a manifest is given); returns the line.
  nlohmann::json Write(const Pair& pair, const SampleInfo& info, Manifest* manifest = nullptr);
  const std::string& out_dir() const { return out_dir_; }
  const WriterOptions& options() const { return options_; }
  static std::string ManifestPath(const std::string& out_dir) { return out_dir + "/" + ManifestFileName(""); }

 private:
  std::string out_dir_;
  WriterOptions options_;
  cv::Mat cached_img1_;  // the last img1 and its PNG bytes
  std::vector<unsigned char> cached_img1_png_;
};


}  // namespace fa
