#pragma once
// Camera-motion presets of DESIGN.md section 6 and the sampling of one motion from them.
#include <array>
#include <string>

#include "flowanything/geometry/rigid3.h"
#include "flowanything/util/enum_names.h"
#include "flowanything/util/rng.h"

namespace fa {

// One component's range. kUniform draws from [lo, hi]; kSymmetric draws a magnitude from [lo, hi]
// and a random sign (MPI-Flow's "+-(U(0, 0.1) + 0.1)" is kSymmetric with lo 0.1, hi 0.2).
struct Range {
  enum Kind { kUniform, kSymmetric } kind = kUniform;
  double lo = 0, hi = 0;
  double Sample(Rng& rng) const;
};

// The presets of DESIGN.md section 6: "driving" (the paper) and "general" (MPI-Flow).
enum class MotionPreset { kDriving, kGeneral };
inline constexpr EnumName<MotionPreset> kMotionPresetNames[] = {{MotionPreset::kDriving, "driving"},
                                                                {MotionPreset::kGeneral, "general"}};

// Ranges for tx, ty, tz (in units of the nearest scene depth, see docs) and ax, ay, az (radians).
struct MotionRanges {
  std::array<Range, 6> c;

  static MotionRanges Preset(MotionPreset preset);
  // By name ("driving", "general"); OptionError("preset") for an unknown one.
  static MotionRanges Preset(const std::string& name);
  // The preset scaled by `factor` (object motions are the camera ranges scaled by 0.5).
  MotionRanges Scaled(double factor) const;
  // Overrides one component, e.g. Override("tz", -0.1, 0.1). Names: tx ty tz ax ay az.
  void Override(const std::string& component, double lo, double hi);
  // The same from option text "NAME:LO,HI" (LO, HI finite); else OptionError(field, ...) quoting it.
  void Override(const std::string& text, const std::string& field);

  // The largest |translation| and |angle| any sample can have, for sizing background bands.
  double MaxTranslation() const;
  double MaxAngle() const;
};

// Draws tx, ty, tz, ax, ay, az in that order; translations are multiplied by `translation_scale`.
Rigid3 SampleMotion(const MotionRanges& ranges, double translation_scale, Rng& rng);

}  // namespace fa
