// util/error.h: advice names option fields, which the library spells as fields and the CLI as flags.
#include <gtest/gtest.h>

#include <string>

#include "flowanything/util/error.h"

namespace fa {
namespace {

std::string AsFlag(const std::string& field) {
  std::string f = "--" + field;
  for (char& c : f)
    if (c == '_') c = '-';
  return f;
}

TEST(Error, FieldRefIsTheFieldInWhatAndAFlagWhenSpelled) {
  const Error e = FileError("out/", "already holds a dataset (" + FieldRef("resume") + " continues it, " +
                                        FieldRef("max_megapixels") + " 2)");
  EXPECT_STREQ(e.what(), "out/: already holds a dataset (resume continues it, max_megapixels 2)");
  EXPECT_EQ(e.Spelled(AsFlag), "out/: already holds a dataset (--resume continues it, --max-megapixels 2)");
}

TEST(Error, TextWithoutFieldRefsIsUnchanged) {
  for (const std::string text : {"", "plain", "braces {resume} stay"}) EXPECT_EQ(SpellFields(text, AsFlag), text) << text;
  // Stray marks (a file name may hold them) never reach the user raw.
  EXPECT_EQ(SpellFields("a lone \x1e mark", AsFlag), "a lone ? mark");
  EXPECT_EQ(SpellFields("end \x1f", AsFlag), "end ?");
  EXPECT_EQ(SpellFields("\x1f\x1e\x1ex\x1f", AsFlag), std::string("?") + "?--x");
  std::string two = "x";
  two.append(FieldRef("a")).append(FieldRef("b_c")).append("y");
  EXPECT_EQ(SpellFields(two, AsFlag), "x--a--b-cy");
}

TEST(Error, OptionErrorNamesItsFieldAsAFieldRef) {
  const OptionError e("object_motion", ": only 2 objects; set " + FieldRef("objects") + " higher");
  EXPECT_STREQ(e.what(), "object_motion: only 2 objects; set objects higher");
  EXPECT_EQ(SpellFields(e.rest(), AsFlag), ": only 2 objects; set --objects higher");
  // Caught as an fa::Error (as the runner does for a failed input), it still spells as flags.
  const Error& base = e;
  EXPECT_EQ(base.Spelled(AsFlag), "--object-motion: only 2 objects; set --objects higher");
}

}  // namespace
}  // namespace fa
