// Issue #13: a photo that needs more memory than there is is a recorded failure that says what to
// do, not an internal error; webdataset key collisions are refused before anything is written.
#include <gtest/gtest.h>

#include <filesystem>
#include <new>

#include "flowanything/controllers/runner.h"
#include "flowanything/dataset/jsonl.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

TEST(RunnerHardening, OutOfMemoryIsARecordedFailure) {
  const std::string out = testing::MakeTempDir("oom") + "/ds";
  const std::vector<InputItem> items = {{"big.png", "", "", "big"}, {"other.png", "", "", "other"}};
  const SceneLoader load = [](const InputItem&) -> LoadedScene { throw std::bad_alloc(); };
  RunOptions o;
  const RunSummary s = RunDataset(items, load, o, out);
  EXPECT_EQ(s.failed, 2);
  const std::vector<JsonLine> f = ReadJsonLines(out + "/failures.jsonl", JsonLinesMode::kStrict);
  ASSERT_EQ(f.size(), 2u);
  const std::string m = f[0].value["message"].get<std::string>();
  EXPECT_NE(m.find("out of memory while loading"), std::string::npos) << m;
  EXPECT_NE(m.find("(try a lower max_megapixels or a smaller photo)"), std::string::npos) << m;
  EXPECT_EQ(m.find_first_of("\x1e\x1f"), std::string::npos) << "a raw field mark in failures.jsonl";
}

TEST(RunnerHardening, WebDatasetKeyCollisionRefusedBeforeWriting) {
  const std::string out = testing::MakeTempDir("keys") + "/ds";
  const std::vector<InputItem> items = {{"p/a.x.png", "", "", "a.x"}, {"p/a_x.png", "", "", "a_x"}};
  const SceneLoader load = [](const InputItem& it) -> LoadedScene { throw FileError(it.image, "not loaded in this test"); };
  RunOptions o;
  o.writer.layout = Layout::kWebDataset;
  try {
    RunDataset(items, load, o, out);
    ADD_FAILURE() << "not refused";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("p/a.x.png"), std::string::npos) << m;
    EXPECT_NE(m.find("p/a_x.png"), std::string::npos) << m;
  }
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace fa
