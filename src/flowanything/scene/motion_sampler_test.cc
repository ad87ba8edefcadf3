// Motion presets by enum and name, and range overrides from option text.
#include "flowanything/scene/motion_sampler.h"

#include <gtest/gtest.h>

#include "flowanything/util/error.h"

namespace fa {
namespace {

TEST(MotionRanges, PresetByEnumIsPresetByName) {
  for (const auto& e : kMotionPresetNames) {
    const MotionRanges a = MotionRanges::Preset(e.value), b = MotionRanges::Preset(e.name);
    for (int i = 0; i < 6; ++i) {
      EXPECT_EQ(a.c[i].lo, b.c[i].lo) << e.name;
      EXPECT_EQ(a.c[i].hi, b.c[i].hi) << e.name;
      EXPECT_EQ(a.c[i].kind, b.c[i].kind) << e.name;
    }
  }
  try {
    MotionRanges::Preset("city");
    FAIL();
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "preset");
    EXPECT_STREQ(e.what(), "preset: unknown preset 'city' (driving, general)");
  }
}

TEST(MotionRanges, OverrideFromTextNamesTheFieldAndTheText) {
  MotionRanges r = MotionRanges::Preset(MotionPreset::kDriving);
  r.Override("tz:-0.1,0.25", "range");
  EXPECT_EQ(r.c[2].lo, -0.1);
  EXPECT_EQ(r.c[2].hi, 0.25);
  EXPECT_EQ(r.c[2].kind, Range::kUniform);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"tz", "range: expected NAME:LO,HI, got 'tz'"},
      {"tz:1", "range: expected NAME:LO,HI, got 'tz:1'"},
      {"tz:1,2,3", "range: expected NAME:LO,HI, got 'tz:1,2,3'"},
      {"tz:a,1", "range: 'a' is not a number"},
      {"tz:nan,1", "range: LO and HI must be finite with LO <= HI, got 'tz:nan,1'"},
      {"tz:1,0", "range: LO and HI must be finite with LO <= HI, got 'tz:1,0'"},
      {"tq:0,1", "range: unknown component 'tq' (tx ty tz ax ay az)"},
  };
  for (const auto& [text, message] : bad) {
    try {
      r.Override(text, "range");
      ADD_FAILURE() << text;
    } catch (const OptionError& e) {
      EXPECT_EQ(e.field(), "range") << text;
      EXPECT_EQ(std::string(e.what()), message) << text;
    }
  }
}

}  // namespace
}  // namespace fa
