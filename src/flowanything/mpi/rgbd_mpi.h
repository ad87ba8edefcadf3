#pragma once
// The built-in MPI from one image and its disparity (DESIGN.md section 3), no network needed.
#include <opencv2/core.hpp>

#include "flowanything/mpi/mpi.h"

namespace fa {

struct RgbdMpiOptions {
  int planes = 64;
  // Width in pixels of the completed background band behind depth edges; 0 turns completion off.
  // Size it to the largest parallax of the motion (BackgroundBandFor below).
  int background_band = 0;
  // Pixels of parallax per unit of disparity difference for the motion (focal * |t|); bounds the
  // band at each edge by what that edge can actually reveal. 0: the full band everywhere.
  double parallax_per_disparity = 0;
  // With a segment mask: also complete the background into the pixels outside the segment (for
  // the background segment, whose objects move away and uncover what lay behind them).
  bool fill_outside_segment = false;
  // Closes slanted surfaces: a pixel whose 8-neighbour lies behind it by at most this many plane
  // steps (depth continuous there) also puts its colour, opaque, on every plane between its back
  // plane and that neighbour's back plane, so that the surface has no cracks when the view
  // stretches it. Invisible in the source view (behind the pixel's opaque back plane), so flow and
  // the source image are unchanged. 0 turns it off; larger gaps are depth edges.
  double close_gap = 0;

  // Every field in range; throws fa::OptionError naming it. BuildRgbdMpi calls it.
  void Check() const;
};

// A second surface behind the visible one: where the camera uncovers the far side of a depth
// edge, this is what shows. disparity 0 = no background surface at that pixel.
struct BackgroundLayer {
  cv::Mat3f colour;
  cv::Mat1f disparity;
};

// Extends the far side of each depth edge into the near side, ring by ring, up to `band` pixels:
// a pixel x gets the mean colour and disparity of those 8-neighbours whose (surface or already
// extended) disparity lies behind x's own by more than `min_gap`. Deterministic and O(band area).
// With parallax_per_disparity > 0 a pixel is filled only as far inside the edge as the motion can
// uncover: (its disparity - the background's) * parallax_per_disparity pixels, plus margin.
// With a `member` mask (one segment of the image), only members are surfaces; with fill_outside,
// non-members next to members (where a moving object was) are filled from them up to `band` deep.
BackgroundLayer CompleteBackground(const cv::Mat3b& image, const cv::Mat1f& disparity, int band,
                                   double min_gap, double parallax_per_disparity = 0,
                                   const cv::Mat1b& member = cv::Mat1b(), bool fill_outside = false);

// Every pixel sits on the two planes bracketing its disparity with weights linear in disparity:
// front plane opacity 1 - f, back plane opacity 1 (f = fractional plane position), so that the
// source view renders I_s exactly and the expected disparity equals the pixel's. The background
// layer goes on the planes bracketing its own disparity, behind the opaque back plane.
// With `member` (CV_8U, nonzero = in the segment) the MPI holds only that segment, DESIGN.md
// section 5: A_n^k = A_n M_k; with background completion the pixels outside the segment that
// border it get the completed background as their only surface.
Mpi BuildRgbdMpi(const cv::Mat3b& image, const cv::Mat1f& disparity, double p_min, double p_max,
                 const RgbdMpiOptions& options, const cv::Mat1b& member = cv::Mat1b());

// Band width for motions with translation up to `max_translation` (scene units) seen with focal
// length `focal`: the largest parallax between the nearest and the farthest plane, plus margin.
int BackgroundBandFor(double focal, double max_translation, double p_min, double p_max, int width, int height);

}  // namespace fa
