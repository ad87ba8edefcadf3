// util/path.h: one lower-cased extension, one photo list for every command.
#include <gtest/gtest.h>

#include "flowanything/util/path.h"

namespace fa {
namespace {

TEST(Path, LowerExtensionFollowsFilesystemRules) {
  EXPECT_EQ(LowerExtension("dir/A.PNG"), ".png");
  EXPECT_EQ(LowerExtension("a.tar.GZ"), ".gz");
  EXPECT_EQ(LowerExtension("dir.d/noext"), "");
  EXPECT_EQ(LowerExtension(".hidden"), "");
  EXPECT_EQ(LowerExtension("caf\xc3\xa9.J\xc3\x89G"), ".j\xc3\x89g");  // ASCII only
}

TEST(Path, HasExtension) {
  EXPECT_TRUE(HasExtension("x/d.PFM", {".png", ".pfm"}));
  EXPECT_FALSE(HasExtension("x/d.pfm.partial", {".png", ".pfm"}));
  EXPECT_FALSE(HasExtension("png", {".png"}));
}

// generate, flow and eval used to disagree on .webp and .pgm; OpenCV 4.6 reads both.
TEST(Path, OneImageListForEveryCommand) {
  for (const char* p : {"a.png", "a.JPG", "a.jpeg", "a.bmp", "a.tif", "a.TIFF", "a.webp", "a.ppm", "a.pgm"})
    EXPECT_TRUE(IsImagePath(p)) << p;
  for (const char* p : {"a.flo", "a.pfm", "a.txt", "a.png.partial", "png", "a.exr"}) EXPECT_FALSE(IsImagePath(p)) << p;
}

}  // namespace
}  // namespace fa
