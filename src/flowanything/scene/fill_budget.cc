#include "flowanything/scene/fill_budget.h"

#include <cmath>

#include <opencv2/calib3d.hpp>

#include "flowanything/util/error.h"
#include "flowanything/util/rng.h"

namespace fa {

void FillBudget::Check() const {
  if (!(max_fill > 0) || !std::isfinite(max_fill))
    throw OptionError("max_fill", ": must be finite and > 0 (>= 1 turns the budget off)");
  if (max_redraws < 0 || max_redraws > 100) throw OptionError("max_fill", ": redraws must be in 0..100");
  if (!(scale_step > 0 && scale_step < 1)) throw OptionError("max_fill", ": scale step must be in (0, 1)");
  if (max_scale_steps < 0 || max_scale_steps > 100) throw OptionError("max_fill", ": scale steps must be in 0..100");
}

uint64_t RedrawSeed(uint64_t pair_seed, int k) {
  Rng rng(pair_seed ^ (0x7265647261770000ull + static_cast<uint64_t>(k)));
  return rng.NextU64();
}

Rigid3 ScaleMotion(const Rigid3& m, double s) {
  cv::Mat rvec;
  cv::Rodrigues(cv::Mat(m.R), rvec);
  rvec *= s;
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  Rigid3 out;
  out.R = cv::Matx33d(r);
  out.t = m.t * s;
  return out;
}

}  // namespace fa
