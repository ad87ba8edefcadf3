// util/enum_names.h: one table gives the parser, the printer and the message's list of choices.
#include <gtest/gtest.h>

#include "flowanything/util/enum_names.h"

namespace fa {
namespace {

enum class Colour { kRed, kGreen };
constexpr EnumName<Colour> kColours[] = {{Colour::kRed, "red"}, {Colour::kGreen, "green"}};

TEST(EnumNames, ParsePrintAndList) {
  EXPECT_EQ(EnumFromName(kColours, "green", "colour"), Colour::kGreen);
  EXPECT_STREQ(EnumToName(kColours, Colour::kRed), "red");
  EXPECT_STREQ(EnumToName(kColours, static_cast<Colour>(7)), "?");
  EXPECT_EQ(EnumNameList(kColours), "red, green");
}

TEST(EnumNames, UnknownNameIsAnOptionErrorOfTheField) {
  try {
    EnumFromName(kColours, "Red", "paint_colour", "colour");  // case-sensitive
    FAIL() << "no error";
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "paint_colour");
    EXPECT_EQ(e.rest(), ": unknown colour 'Red' (red, green)");
  }
}

}  // namespace
}  // namespace fa
