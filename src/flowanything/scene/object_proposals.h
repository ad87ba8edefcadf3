#pragma once
// Moving objects for photos without masks or a segmentation model, weight-free (docs/method.md).
// Proposals are whole regions: a Felzenszwalb graph segmentation (OpenCV ximgproc) of colour and
// depth together, whose adjacent regions are merged wherever the disparity runs on continuously
// across their shared border (so a textured object of one continuous depth is one region, and a
// flower's centre is part of its flower unless its depth separates it). The objects are first the
// regions holding the places that stand clearly in front of their surroundings
// (ProposeObjectsFromDepth), then, while fewer than wanted, the regions ranked by how much nearer
// they are than the ring around them. A region continuous in depth with an object already taken is
// not taken as another object, nor is a candidate whose depth runs on into a region outside it
// along a good part of its border (a piece of something larger). Each object's border is snapped at
// full resolution to the nearer depth (or, where the depths on both sides agree or the pixel's
// lies on the blurred ramp between them, colour) side, then grown by border_grow px.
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
  double edge_step = 1.5;          // a depth edge: disparity 3 working px apart differs by this many plane steps
  double max_edge_share = 0.3;     // regions merge when at most this share of their shared border is a depth edge
  // The snapped border grown by this many px: the pixels of the edge blend the object's colour with
  // the background's, and left in the background they stay behind as an outline of the moved object.
  int border_grow = 1;
  // Whole objects, not pieces: a candidate is dropped when its border pairs with one region outside
  // it, at least 10 % of its border, are at most this share depth edges. Pieces of a region too
  // large to be one object (the cat filling chelsea.png, cut by max_area) and the front part of a
  // depth ramp run on like that. So does an object whose depth meets its floor's where it stands,
  // when the area cap kept it from merging with the floor (colour does not count, as a flower's
  // centre must stay with it): weight-free proposals cannot tell it from a piece of the floor.
  // Negative: no candidate is dropped for it.
  double max_run_on_edge_share = 0.2;
  void Check() const;              // throws fa::Error on a bad value
};

// An instance image (0 = background, 1..n by decreasing area) of the proposals.
cv::Mat1i ProposeObjects(const cv::Mat3b& image, const cv::Mat1f& disparity, double p_min, double p_max,
                         const ObjectProposalOptions& options);

}  // namespace fa
