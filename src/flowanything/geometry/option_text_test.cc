// Motions and intrinsics as option text: parsed and checked in the library, errors naming the field.
#include <gtest/gtest.h>

#include <functional>
#include <limits>

#include "flowanything/geometry/intrinsics.h"
#include "flowanything/geometry/rigid3.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"
#include "flowanything/util/format.h"

namespace fa {
namespace {

// The OptionError's what() of f(), or "" when it throws none.
std::string ErrorOf(const std::function<void()>& f) {
  const std::optional<OptionError> e = testing::OptionErrorOf(f);
  return e ? e->what() : "";
}

TEST(OptionText, NumbersNameTheFieldAndTheItem) {
  EXPECT_EQ(ParseNumbers("1,2.5,-3", "x"), (std::vector<double>{1, 2.5, -3}));
  EXPECT_EQ(ErrorOf([] { ParseNumbers("1,2a", "range"); }), "range: '2a' is not a number");
}

TEST(OptionText, Rigid3SixOrTwelveNumbersChecked) {
  const Rigid3 m = ParseRigid3("0.1,0,0.2,0,0.01,0", "motion");
  EXPECT_LT(cv::norm(m.R - Rigid3::FromEuler(0.1, 0, 0.2, 0, 0.01, 0).R), 1e-15);
  EXPECT_DOUBLE_EQ(m.t[2], 0.2);
  EXPECT_LT(cv::norm(ParseRigid3("1,0,0,0,1,0,0,0,1,1,2,3", "motion").t - cv::Vec3d(1, 2, 3)), 1e-15);
  EXPECT_EQ(ErrorOf([] { ParseRigid3("1,2,3", "motion"); }), "motion: need 6 numbers (tx,ty,tz,ax,ay,az) or 12 (R row-major, then t)");
  EXPECT_EQ(ErrorOf([] { ParseRigid3("0,0,0,0,10,0", "pose"); }), "pose: angles must be in -2pi..2pi radians, got 10");
  EXPECT_EQ(ErrorOf([] { ParseRigid3("1e9,0,0,0,0,0", "pose"); }), "pose: translations must be in -1e6..1e6 scene units, got 1e+09");
  EXPECT_EQ(ErrorOf([] { ParseRigid3("nan,0,0,0,0,0", "pose"); }), "pose: numbers must be finite, got 'nan,0,0,0,0,0'");
  EXPECT_EQ(ErrorOf([] { ParseRigid3("2,0,0,0,1,0,0,0,1,0,0,0", "pose"); }), "pose: the 9 numbers of R are not a rotation");
}

TEST(OptionText, IntrinsicsParsedAndChecked) {
  const Intrinsics k = ParseIntrinsics("100,110,32,24", "intrinsics");
  EXPECT_EQ(k.fx, 100);
  EXPECT_EQ(k.cy, 24);
  EXPECT_EQ(ErrorOf([] { ParseIntrinsics("0,100,32,24", "intrinsics"); }),
            "intrinsics: need fx,fy,cx,cy, all finite, with fx, fy > 0; got '0,100,32,24'");
  EXPECT_EQ(ErrorOf([] { ParseIntrinsics("1,2,3", "intrinsics2"); }).rfind("intrinsics2: need fx,fy,cx,cy", 0), 0u);
  EXPECT_EQ(ErrorOf([] { CheckIntrinsics({100, 100, std::numeric_limits<double>::infinity(), 1}, "k"); }).rfind("k: need fx,fy,cx,cy", 0), 0u);
  EXPECT_EQ(ErrorOf([] { CheckIntrinsics({100, 100, 1, 1}, "k"); }), "");
}

}  // namespace
}  // namespace fa
