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
  for (const std::string text : {"", "plain", "braces {resume} stay", "a lone \x1e mark", "end \x1f"})
    EXPECT_EQ(SpellFields(text, AsFlag), text) << text;
  std::string two = "x";
  two.append(FieldRef("a")).append(FieldRef("b_c")).append("y");
  EXPECT_EQ(SpellFields(two, AsFlag), "x--a--b-cy");
}

TEST(Error, OptionErrorRestKeepsItsFieldRefsForTheCli) {
  const OptionError e("layout", ": webdataset keys collide; set " + FieldRef("layout") + " to samples");
  EXPECT_STREQ(e.what(), "layout: webdataset keys collide; set layout to samples");
  EXPECT_EQ(SpellFields(e.rest(), AsFlag), ": webdataset keys collide; set --layout to samples");
}

}  // namespace
}  // namespace fa
