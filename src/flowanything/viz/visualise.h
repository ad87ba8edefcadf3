#pragma once
// Pictures beyond the colour wheel: error maps of a prediction against a truth, and the one-image
// sheet of a generated sample.
#include <string>

#include <opencv2/core.hpp>

namespace fa {

// The KITTI devkit's flow error colours: per pixel n = min(epe / 3, 20 epe / ||F_gt||) is put
// through a 10-step log scale from dark blue (n < 1/16) to dark red (n >= 16); n >= 1 is exactly a
// KITTI outlier (epe >= 3 px and >= 5 % of ||F_gt||), so warm colours are outliers. Pixels with
// valid == 0 are black; where `occ` is given and non-zero the colour is halved (the devkit's
// shading of occluded pixels). Returns 8-bit BGR.
cv::Mat3b FlowErrorColour(const cv::Mat2f& pred, const cv::Mat2f& gt, const cv::Mat1b& valid,
                          const cv::Mat1b& occ = cv::Mat1b());
// The devkit's table: for n in [lo, hi) the colour (R, G, B).
struct ErrorColourStep {
  double lo, hi;
  unsigned char r, g, b;
};
inline constexpr ErrorColourStep kKittiErrorColours[10] = {
    {0, 0.0625, 49, 54, 149},     {0.0625, 0.125, 69, 117, 180}, {0.125, 0.25, 116, 173, 209},
    {0.25, 0.5, 171, 217, 233},   {0.5, 1, 224, 243, 248},       {1, 2, 254, 224, 144},
    {2, 4, 253, 174, 97},         {4, 8, 244, 109, 67},          {8, 16, 215, 48, 39},
    {16, 1e9, 165, 0, 38}};

// A labelled 3 x 2 grid of one sample: img1 | img2 | flow colour on top, valid | occ | hole below
// (masks white where set; unknown flow black). The flow colour is normalised by the sample's largest valid |F| or `max_flow`.
cv::Mat3b SampleGrid(const cv::Mat3b& img1, const cv::Mat3b& img2, const cv::Mat2f& flow, const cv::Mat1b& valid,
                     const cv::Mat1b& occ, const cv::Mat1b& hole, double max_flow = 0);

// Draws `text` in the top-left corner of `tile` on a dark box.
void LabelTile(cv::Mat3b& tile, const std::string& text);

}  // namespace fa
