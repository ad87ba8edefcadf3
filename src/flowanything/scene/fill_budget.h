#pragma once
// The fill budget (--max-fill): a sampled motion that leaves more than max_fill of img2 to be
// filled is redrawn from seeds derived from the pair seed, a bounded number of times, and the
// least-filling draw is then scaled down step by step until it fits. Everything depends on the
// pair seed alone, so results do not depend on threads or order.
#include <cstdint>

#include "flowanything/geometry/rigid3.h"

namespace fa {

struct FillBudget {
  double max_fill = 0.4;    // largest filled share of img2 (the fill mask, hole.png); >= 1 turns the budget off
  int max_redraws = 4;      // fresh draws after the first before scaling
  double scale_step = 0.7;  // each scaling step multiplies translations and rotation angles by this
  int max_scale_steps = 12; // then the smallest motion is kept, whatever its fill
  void Check() const;       // throws fa::OptionError("max_fill", ...) on a bad value
};

// What the budget did to a sample (recorded in the manifest).

// Seed of redraw k (k >= 1) of a pair: SplitMix64 of the pair seed and k.
uint64_t RedrawSeed(uint64_t pair_seed, int k);

// The motion with its translation and rotation angle (axis-angle) multiplied by s.
Rigid3 ScaleMotion(const Rigid3& m, double s);

}  // namespace fa
