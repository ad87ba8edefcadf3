// Layering test input: io is below dataset, so this call into dataset must fail to link when
// linked with fa_io's declared dependencies only (test layering_violation expects the failure).
#include "flowanything/dataset/sample.h"

int LayeringViolation() {
  const cv::Mat2f flow(2, 2, cv::Vec2f(0, 0));
  const cv::Mat1b ones(2, 2, 1);
  return static_cast<int>(fa::ComputeStats(flow, ones, ones, ones).hole_fraction);
}
