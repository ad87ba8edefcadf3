#pragma once
// The depth a moving object keeps: as deep as it is wide at most (docs/method.md, "Depth within an object").
//
// A monocular depth map is blurred across an object's silhouette: its border pixels ramp from the
// object's depth towards the background's (on flower.jpg with tcmonodepth the flower's own pixels
// span disparities 0.03 to 1, the whole scene's range). Moved rigidly, such an object is a sheet
// from its front to the background: its far pixels lag behind the near ones by the parallax of
// that whole range, smear a ghost of the object over the region it vacates and scatter specks of
// it over the background. So each object's pixels are held to a slab about its median depth z_m
// whose thickness is the object's width there: z in [z_m - W/2, z_m + W/2], W = the larger side of
// its bounding box in pixels over the focal length, times z_m (a compact body is about as deep as
// it is wide). And since the ramp is the depth map's blur, not the object's shape, a pixel within e
// of the object's border (e = an eighth of its bounding box's smaller side; the image frame is no
// border) is no farther than its nearest interior pixel of known depth (the object eroded by e)
// when that is within 2e of it (a part too thin for an interior keeps its depth): on flower.jpg the
// flower's outer pixels otherwise sat at the slab's back and, moved with it, trailed it as a bright
// rim and specks over what it vacates. The background is unchanged, and so are the pixels of
// unknown depth unless they are rendered (hold_unknown).
#include <opencv2/core.hpp>

#include "flowanything/geometry/intrinsics.h"

namespace fa {

// `disparity` (1 / depth, > 0) with the pixels of each object k = 1..max(labels) clamped to its
// slab and held to its interior. `known` (may be empty: all known) excludes pixels from the median,
// the bounding box and the interior; the pixels it excludes are left as they are, or, with
// hold_unknown (they are rendered, at their farthest neighbour's depth), clamped to the slab and
// given their nearest interior pixel's depth.
cv::Mat1f BoundObjectDepths(const cv::Mat1f& disparity, const cv::Mat1b& labels, const cv::Mat1b& known,
                            const Intrinsics& intrinsics, bool hold_unknown = false);

}  // namespace fa
