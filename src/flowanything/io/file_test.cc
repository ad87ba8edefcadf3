// io/file.h's atomic writes: one temporary name (FINAL.partial), nothing left behind on an error,
// errors that name the file asked for.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "flowanything/io/file.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

std::string Text(const std::string& path) {
  const std::vector<unsigned char> b = ReadFileBytes(path);
  return std::string(b.begin(), b.end());
}

TEST(AtomicWrite, OneTemporaryNameThatScansRecognise) {
  EXPECT_EQ(PartialPath("/d/a_000.png"), "/d/a_000.png.partial");
  EXPECT_TRUE(IsPartialName("a_000.partial"));
  EXPECT_TRUE(IsPartialName(PartialPath("manifest.jsonl")));
  EXPECT_FALSE(IsPartialName(".partial"));  // nothing before the suffix
  EXPECT_FALSE(IsPartialName("a_000.png"));
  EXPECT_FALSE(IsPartialName(".partial-a.png"));
}

TEST(AtomicWrite, ReplacesTheFileWhole) {
  const std::string d = testing::MakeTempDir("atomic"), p = d + "/out.txt";
  WriteFileAtomically(p, std::string_view("first"));
  WriteFileAtomically(p, std::string_view("second"));
  EXPECT_EQ(Text(p), "second");
  EXPECT_FALSE(fs::exists(PartialPath(p)));
}

TEST(AtomicWrite, AnUncommittedGuardLeavesNothing) {
  const std::string d = testing::MakeTempDir("atomic"), p = d + "/out.txt";
  WriteFileAtomically(p, std::string_view("old"));
  {
    AtomicFile f(p);
    f.Write(std::string_view("new"));
    EXPECT_TRUE(fs::exists(f.temp_path()));
  }  // an exception on the way: no Commit
  EXPECT_EQ(Text(p), "old");
  EXPECT_FALSE(fs::exists(PartialPath(p)));
  {  // a folder guarded the same way goes whole
    AtomicFile dir(d + "/sample");
    fs::create_directories(dir.temp_path());
    WriteFileBytes(dir.temp_path() + "/a.png", std::vector<unsigned char>{1, 2});
  }
  EXPECT_FALSE(fs::exists(d + "/sample.partial"));
  AtomicFile dir(d + "/sample");
  fs::create_directories(dir.temp_path());
  dir.Commit();
  EXPECT_TRUE(fs::is_directory(d + "/sample"));
}

TEST(AtomicWrite, ErrorsNameTheFileAskedFor) {
  const std::string d = testing::MakeTempDir("atomic"), p = d + "/no/such/dir/out.txt";
  try {
    WriteFileAtomically(p, std::string_view("x"));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(p + ": cannot write", 0), 0u) << e.what();
  }
  AtomicFile f(d + "/out.txt");
  try {
    f.WriteWith([](const std::string& temp) { throw FileError(temp, "broken"); });
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), d + "/out.txt: broken");
  }
  // Committing what was never written says which file could not be written.
  try {
    f.Commit();
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(d + "/out.txt: cannot write (", 0), 0u) << e.what();
  }
}

}  // namespace
}  // namespace fa
