#pragma once
// Depth-ordered compositing of separately rendered segments (DESIGN.md section 5): per target
// pixel the segments are composited front to back in order of their rendered depth, so whatever
// is nearer covers what is behind it, whichever segment it belongs to.
#include <vector>

#include "flowanything/render/renderer.h"

namespace fa {

// hard_objects: segments 1.. (objects) count as opaque where their coverage is at least 0.5 and
// absent elsewhere; segment 0 (the background) composites with its soft coverage.
// front (optional): per pixel the segment that contributes most of its coverage (0 where none does).
TargetView CompositeByDepth(const std::vector<TargetView>& segments, bool hard_objects = true,
                            cv::Mat1b* front = nullptr);

// The source-view result of several segments: each pixel takes the view of the segment its
// label names (labels: 0 = background = views[0], k = views[k]).
SourceView SelectByLabel(const std::vector<SourceView>& views, const cv::Mat1b& labels);

}  // namespace fa
