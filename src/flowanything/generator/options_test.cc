// The generator's options checked in the library: every bad field is an OptionError naming it,
// and the option texts (object motions) are parsed with their type.
#include <gtest/gtest.h>

#include <functional>

#include "flowanything/generator/pair_generator.h"
#include "flowanything/generator/scene_loader.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

// The field of the OptionError f() throws, or "" when it throws none.
std::string FieldOf(const std::function<void()>& f) {
  const std::optional<OptionError> e = testing::OptionErrorOf(f);
  return e ? e->field() : "";
}

TEST(GeneratorOptionsCheck, EachBadFieldNamed) {
  EXPECT_EQ(FieldOf([] { GeneratorOptions().Check(); }), "");
  auto bad = [](const std::function<void(GeneratorOptions&)>& set) {
    GeneratorOptions o;
    set(o);
    return FieldOf([&] { o.Check(); });
  };
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.planes = 1; }), "planes");
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.objects.pick.max_objects = 300; }), "objects");
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.objects.pick.min_area_fraction = 2; }), "min_object_area");
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.objects.pick.order = static_cast<ObjectOrder>(7); }), "object_order");
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.objects.motion_scale = -1; }), "object_scale");
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.objects.explicit_own[1] = {}; }), "object_motion");
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.inpainter = nullptr; }), "inpaint");
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.missing_depth = static_cast<MissingDepth>(9); }), "missing_depth");
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.close_gap = -1; }), "close_gap");
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.crack_radius = 9; }), "crack_radius");
  EXPECT_EQ(bad([](GeneratorOptions& o) { o.budget.max_fill = 0; }), "max_fill");
}

TEST(GeneratorOptionsCheck, ExplicitObjectMotionFromText) {
  ObjectOptions o;
  o.AddExplicitOwn("2:0.1,0,0,0,0,0", "object_motion");
  ASSERT_EQ(o.explicit_own.count(2), 1u);
  EXPECT_DOUBLE_EQ(o.explicit_own[2].t[0], 0.1);
  for (const char* text : {"0:0,0,0,0,0,0", "x:0,0,0,0,0,0", "0,0,0,0,0,0", "1:0,0,0,0,0,99", "1:0,0",
                           "1x:0,0,0,0,0,0", "+1:0,0,0,0,0,0", "2:0,0,0,0,0,0"}) {  // the last: K 2 twice
    try {
      o.AddExplicitOwn(text, "object_motion");
      ADD_FAILURE() << text;
    } catch (const OptionError& e) {
      EXPECT_EQ(e.field(), "object_motion") << text;
    }
  }
  try {
    o.AddExplicitOwn("x:0,0,0,0,0,0", "object_motion");
  } catch (const OptionError& e) {
    EXPECT_STREQ(e.what(), "object_motion: expected K:tx,ty,tz,ax,ay,az (K from 1), got 'x:0,0,0,0,0,0'");
  }
}

TEST(SceneInputsCheck, EachBadFieldNamed) {
  EXPECT_EQ(FieldOf([] { SceneInputs().Check(); }), "");
  auto bad = [](const std::function<void(SceneInputs&)>& set) {
    SceneInputs in;
    set(in);
    return FieldOf([&] { in.Check(); });
  };
  EXPECT_EQ(bad([](SceneInputs& in) { in.depth_kind = static_cast<DepthKind>(5); }), "depth_kind");
  EXPECT_EQ(bad([](SceneInputs& in) { in.depth_scale = 0; }), "depth_scale");
  EXPECT_EQ(bad([](SceneInputs& in) { in.intrinsics = Intrinsics{0, 100, 32, 24}; }), "intrinsics");
  EXPECT_EQ(bad([](SceneInputs& in) { in.intrinsics = Intrinsics{100, 100, 32, 24}; }), "");
  EXPECT_EQ(bad([](SceneInputs& in) { in.fov_deg = 180; }), "fov");
  EXPECT_EQ(bad([](SceneInputs& in) { in.max_megapixels = -1; }), "max_megapixels");
}

TEST(EnumNameTables, NamesRoundTrip) {
  for (const auto& e : kMissingDepthNames) EXPECT_EQ(ParseMissingDepth(e.name), e.value);
  for (const auto& e : kDepthKindNames) EXPECT_EQ(ParseDepthKind(e.name), e.value);
  EXPECT_STREQ(EnumToName(kObjectOrderNames, ObjectOrder::kRandom), "random");
  EXPECT_EQ(EnumFromName(kObjectOrderNames, "largest", "object_order"), ObjectOrder::kLargest);
}

}  // namespace
}  // namespace fa
