#pragma once
// A rendered training sample in memory: the two frames, the forward flow and its masks, depth, and
// what moved. The generator makes it; the dataset writer encodes it; nothing here does either.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowanything/geometry/rigid3.h"

namespace fa {

// One segment of a rendered pair: label 0 is the background, moving with the camera.
struct SegmentRecord {
  int label = 0;
  int instance = 0;  // id in the instance image (0 for the background)
  int area = 0;
  Rigid3 own;        // the object's own motion
  Rigid3 motion;     // the full motion X_t = R X_s + t of this segment's points
};

struct PairStats {
  double flow_mean = 0, flow_max = 0;  // |F| over valid pixels
  double occluded_fraction = 0;        // occ among valid source pixels
  double hole_fraction = 0;            // holes among target pixels
};


// What the fill budget did to a pair's motion.
struct FillRecord {
  double fill_fraction = 0;  // filled share of img2 of the kept motion
  int redraws = 0;           // draws after the first (0: the first draw was kept)
  double motion_scale = 1;   // factor applied to the kept draw (1: none)
};

struct Pair {
  cv::Mat3b img1, img2;
  cv::Mat2f flow;
  cv::Mat1b valid, occ;
  cv::Mat1b hole;     // the fill mask: img2 pixels whose colour did not come from a pixel visible in img1
  cv::Mat1b outside;  // the fill pixels no scene depth maps into img1's frame (content entering the frame)
  cv::Mat1b fill_reasons;  // why each hole pixel is filled (render/fill_mask.h FillReason; 0 = not); not written
  cv::Mat1b img2_segments;  // the segment each img2 pixel shows most (0 background, k object k); not written
  cv::Mat1f depth1, depth2;  // source depth z_s, rendered target depth D_t (0 in holes)
  cv::Mat1b labels;          // segment of each source pixel
  Rigid3 motion;             // the camera's
  std::vector<SegmentRecord> segments;
  PairStats stats;
  FillRecord fill;            // what the fill budget did (ImageScene::Sample)
  int objects_requested = 0;  // objects asked for (GeneratorOptions)
  std::string filler;         // the inpainter's name
};

// Flow magnitude, occluded and hole fractions of a pair's maps.
PairStats ComputeStats(const cv::Mat2f& flow, const cv::Mat1b& valid, const cv::Mat1b& occ, const cv::Mat1b& hole);

}  // namespace fa
