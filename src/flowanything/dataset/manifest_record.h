#pragma once
// One manifest line as a typed record, with the one conversion to and from JSON. Writers build a
// record; readers get one back with every field's type checked (an error names the line and the
// field). Fields this version does not know are kept in `extra` and written back unchanged.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flowanything/dataset/sample.h"
#include "flowanything/geometry/intrinsics.h"
#include "flowanything/geometry/rigid3.h"

namespace fa {

struct SegmentEntry {
  int label = 0;     // 0: background
  int instance = 0;  // id in the instance image
  int area = 0;      // source pixels
  Rigid3 motion;     // full motion X_t = R X_s + t of the segment's points
  std::optional<Rigid3> own;  // objects: their own motion
};

struct ManifestRecord {
  std::string id;
  std::string source;      // the photo as given
  std::string depth;       // depth file, model or prior
  std::string depth_kind;  // depth | disparity | inverse
  uint64_t seed = 0;
  int pair = 0;
  int width = 0, height = 0;
  Intrinsics intrinsics;
  Rigid3 motion;  // the camera's, X_t = R X_s + t
  int planes = 0;
  double disparity_min = 0, disparity_max = 0;
  std::map<std::string, std::string> files;  // role -> path relative to the dataset folder (or tar member)
  int objects = 0;            // objects placed (also written as objects_placed)
  int objects_requested = 0;  // objects asked for; fewer are placed when the photo has fewer
  std::vector<SegmentEntry> segments;
  PairStats stats;
  double out_of_frame_fraction = 0;  // stats: filled img2 pixels that entered the frame
  std::string filler;         // the inpainter that filled `hole` pixels
  FillRecord fill;            // fill_fraction, motion_redraws, motion_scale
  std::string shard;     // webdataset: the tar holding the sample; "" otherwise
  nlohmann::json extra = nlohmann::json::object();  // unknown fields, kept

  nlohmann::json ToJson() const;
  // Throws fa::Error "WHERE: field 'width' must be an integer" etc. Only id and files are required.
  static ManifestRecord FromJson(const nlohmann::json& j, const std::string& where);
};

nlohmann::json MotionJson(const Rigid3& m);  // {"R": [9, row-major], "t": [3]}
nlohmann::json IntrinsicsJson(const Intrinsics& k);

}  // namespace fa
