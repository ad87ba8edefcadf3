#include "flowanything/scene/motion_sampler.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "flowanything/util/error.h"
#include "flowanything/util/format.h"

namespace fa {

double Range::Sample(Rng& rng) const {
  const double v = rng.Uniform(lo, hi);
  return kind == kSymmetric ? rng.Sign() * v : v;
}

MotionRanges MotionRanges::Preset(const std::string& name) {
  return Preset(EnumFromName(kMotionPresetNames, name, "preset", "preset"));
}

MotionRanges MotionRanges::Preset(MotionPreset preset) {
  constexpr double pi = std::numbers::pi;
  MotionRanges r;
  if (preset == MotionPreset::kDriving) {
    r.c = {Range{Range::kUniform, -0.2, 0.2}, Range{Range::kUniform, -0.2, 0.2},
           Range{Range::kUniform, 0.1, 0.35}, Range{Range::kUniform, -pi / 90, pi / 90},
           Range{Range::kUniform, -pi / 90, pi / 90}, Range{Range::kUniform, -pi / 90, pi / 90}};
  } else if (preset == MotionPreset::kGeneral) {
    const Range t{Range::kSymmetric, 0.1, 0.2};
    const Range a{Range::kSymmetric, 0.0, pi / 36 * 0.4};
    r.c = {t, t, t, a, a, a};
  } else {
    throw OptionError("preset", ": unknown preset " + std::to_string(static_cast<int>(preset)));
  }
  return r;
}

MotionRanges MotionRanges::Scaled(double factor) const {
  MotionRanges r = *this;
  for (auto& x : r.c) {
    x.lo *= factor;
    x.hi *= factor;
  }
  return r;
}

void MotionRanges::Override(const std::string& component, double lo, double hi) {
  static const char* names[6] = {"tx", "ty", "tz", "ax", "ay", "az"};
  for (int i = 0; i < 6; ++i) {
    if (component == names[i]) {
      if (!(lo <= hi)) throw OptionError("range", " " + component + ": need lo <= hi");
      c[i] = Range{Range::kUniform, lo, hi};
      return;
    }
  }
  throw OptionError("range", ": unknown component '" + component + "' (tx ty tz ax ay az)");
}

void MotionRanges::Override(const std::string& text, const std::string& field) {
  const size_t colon = text.find(':');
  if (colon == std::string::npos) throw OptionError(field, ": expected NAME:LO,HI, got '" + text + "'");
  const std::vector<double> v = ParseNumbers(text.substr(colon + 1), field);
  if (v.size() != 2) throw OptionError(field, ": expected NAME:LO,HI, got '" + text + "'");
  if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || v[0] > v[1])
    throw OptionError(field, ": LO and HI must be finite with LO <= HI, got '" + text + "'");
  try {
    Override(text.substr(0, colon), v[0], v[1]);
  } catch (const OptionError& e) {
    throw OptionError(field, e.rest());
  }
}

double MotionRanges::MaxTranslation() const {
  double s = 0;
  for (int i = 0; i < 3; ++i) {
    const double m = std::max(std::abs(c[i].lo), std::abs(c[i].hi));
    s += m * m;
  }
  return std::sqrt(s);
}

double MotionRanges::MaxAngle() const {
  double m = 0;
  for (int i = 3; i < 6; ++i) m = std::max({m, std::abs(c[i].lo), std::abs(c[i].hi)});
  return m;
}

Rigid3 SampleMotion(const MotionRanges& ranges, double translation_scale, Rng& rng) {
  double v[6];
  for (int i = 0; i < 6; ++i) v[i] = ranges.c[i].Sample(rng);
  return Rigid3::FromEuler(v[0] * translation_scale, v[1] * translation_scale, v[2] * translation_scale,
                           v[3], v[4], v[5]);
}

}  // namespace fa
