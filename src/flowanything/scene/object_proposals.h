#pragma once
// Moving objects for photos without masks or a segmentation model, weight-free (docs/method.md):
// first the regions that stand clearly in front of their surroundings (ProposeObjectsFromDepth),
// then, while fewer than wanted, regions of a Felzenszwalb graph segmentation (OpenCV ximgproc) of
// colour and depth together, ranked by how much nearer they are than the ring around them.
#include <opencv2/core.hpp>

namespace fa {

struct ObjectProposalOptions {
  int wanted = 1;                  // add graph regions until this many instances exist
  double min_area = 0.005;         // smallest region, share of the image
  double max_area = 0.35;          // largest region, share of the image
  int work_size = 320;             // the graph segmentation runs with the longer side scaled to this, px
  double graph_sigma = 0.8;        // Gaussian smoothing before segmenting (ximgproc)
  double graph_k = 400;            // Felzenszwalb's scale: larger = larger regions
  double depth_weight = 2.0;       // depth channel (0..255 over the disparity range) relative to colour
  double min_contrast = 0.25;      // region mean disparity over its ring's, in plane steps of 64 planes
  void Check() const;              // throws fa::Error on a bad value
};

// An instance image (0 = background, 1..n by decreasing area) of the proposals.
cv::Mat1i ProposeObjects(const cv::Mat3b& image, const cv::Mat1f& disparity, double p_min, double p_max,
                         const ObjectProposalOptions& options);

}  // namespace fa
