// The run plan as pure unit tests: shard filters, resume from every kind of debris, kept failures.
#include "flowanything/controllers/run_plan.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "flowanything/util/error.h"

namespace fa {
namespace {

std::vector<InputItem> Inputs(int n) {
  std::vector<InputItem> v;
  for (int i = 0; i < n; ++i) {
    std::string stem = std::to_string(i);
    stem.insert(stem.begin(), 'p');
    v.push_back({"/in/" + stem + ".png", "", "", stem});
  }
  return v;
}

std::vector<std::string> Sorted(std::vector<std::string> v) {
  std::sort(v.begin(), v.end());
  return v;
}

TEST(RunPlan, ShardsPartitionTheInputs) {
  const auto in = Inputs(50);
  std::vector<int> seen(50, 0);
  for (int i = 0; i < 4; ++i) {
    PlanOptions o;
    o.shard = {i, 4};
    const RunPlan p = MakeRunPlan(in, o, {});
    EXPECT_GT(p.items.size(), 3u) << "shard " << i << " is nearly empty: the hash does not spread";
    for (const InputItem& it : p.items) ++seen[std::stoi(it.stem.substr(1))];
    // Input order is kept within a shard.
    for (size_t k = 1; k < p.items.size(); ++k)
      EXPECT_LT(std::stoi(p.items[k - 1].stem.substr(1)), std::stoi(p.items[k].stem.substr(1)));
  }
  for (int c : seen) EXPECT_EQ(c, 1);
  EXPECT_EQ(Shard::Parse("2/5").Suffix(), "-shard-00002-of-00005");
  EXPECT_EQ(Shard::Parse("2/5").TarPrefix(), "shard-00002-of-00005-");
  EXPECT_EQ(Shard().TarPrefix(), "shard-");
  EXPECT_THROW(Shard::Parse("5/5"), OptionError);
  EXPECT_THROW(Shard::Parse("-1/2"), OptionError);
  EXPECT_THROW(Shard::Parse("1-2"), OptionError);
}

TEST(RunPlan, FreshRunDoesEverything) {
  PlanOptions o;
  o.pairs_per_image = 3;
  DiskState d;
  d.done_ids = {"p0_000"};  // ignored without resume
  d.entries = {{"p0_000", true}, {"p0_000/img1.png", false}};
  const RunPlan p = MakeRunPlan(Inputs(2), o, d);
  EXPECT_EQ(p.total, 6);
  EXPECT_EQ(p.skipped, 0);
  ASSERT_EQ(p.todo.size(), 2u);
  EXPECT_EQ(p.todo[0].pairs, (std::vector<int>{0, 1, 2}));
  EXPECT_TRUE(p.debris.empty());
  EXPECT_EQ(p.Ordinal(1, 2), 5);
}

// Samples layout after a kill: finished samples (in the manifest) are kept and skipped; partial
// folders, renamed-but-unrecorded folders and stray flat files of this run's ids are removed;
// files of other ids or other shards are left alone.
TEST(RunPlan, ResumeRemovesEveryKindOfDebrisAndSkipsWhatIsDone) {
  PlanOptions o;
  o.pairs_per_image = 2;
  o.resume = true;
  DiskState d;
  d.done_ids = {"p0_000", "p0_001", "p1_000"};
  d.entries = {{"manifest.jsonl", false},   {"p0_000", true},         {"p0_000/img1.png", false},
               {"p0_001", true},            {"p1_000", true},         {"p1_001.partial", true},
               {"p1_001.partial/img1.png", false}, {"p2_000", true},  {"p2_000/img2.png", false},
               {"image_1", true},           {"image_1/p2_001.png", false}, {"image_1/p2_001.png.partial", false},
               {"other_000", true},         {"notes.txt", false}};
  const RunPlan p = MakeRunPlan(Inputs(3), o, d);
  EXPECT_EQ(p.skipped, 3);
  ASSERT_EQ(p.todo.size(), 2u);
  EXPECT_EQ(p.todo[0].index, 1u);
  EXPECT_EQ(p.todo[0].pairs, (std::vector<int>{1}));
  EXPECT_EQ(p.todo[1].pairs, (std::vector<int>{0, 1}));
  EXPECT_EQ(Sorted(p.debris), Sorted({"p1_001.partial", "p2_000", "image_1/p2_001.png", "image_1/p2_001.png.partial"}));
}

TEST(RunPlan, WebDatasetFreshRunRemovesOldTarsOfThisShardOnly) {
  PlanOptions o;
  o.layout = Layout::kWebDataset;
  o.tar_shard_size = 2;
  DiskState d;
  d.entries = {{"shard-000000.tar", false}, {"shard-000001.tar.partial", false}, {"shard-00001-of-00002-000000.tar", false},
               {"shard-0000x0.tar", false}};
  const RunPlan p = MakeRunPlan(Inputs(3), o, d);
  EXPECT_EQ(Sorted(p.debris), Sorted({"shard-000000.tar", "shard-000001.tar.partial"}));
  EXPECT_EQ(p.Tars(), 2);
  EXPECT_EQ(p.TarName(1), "shard-000001.tar");
}

// Resume of tar shards: complete tars are skipped whole, partial ones redone; a complete tar whose
// manifest lines a kill cut off is recovered; a changed input list is refused.
TEST(RunPlan, WebDatasetResume) {
  PlanOptions o;
  o.layout = Layout::kWebDataset;
  o.tar_shard_size = 2;
  o.resume = true;
  DiskState d;
  d.entries = {{"shard-000000.tar", false}, {"shard-000001.tar", false}, {"shard-000002.tar.partial", false}};
  d.tar_of_id = {{"p0_000", "shard-000000.tar"}, {"p1_000", "shard-000000.tar"}};  // tar 1's lines were cut off
  d.done_ids = {"p0_000", "p1_000"};
  const RunPlan p = MakeRunPlan(Inputs(5), o, d);
  EXPECT_EQ(p.skipped, 4);
  ASSERT_EQ(p.todo.size(), 1u);
  EXPECT_EQ(p.todo[0].index, 4u);
  EXPECT_EQ(p.debris, (std::vector<std::string>{"shard-000002.tar.partial"}));
  EXPECT_EQ(p.tars_to_recover, (std::vector<long>{1}));

  d.tar_of_id["p2_000"] = "shard-000000.tar";  // p2 was in tar 0 before: the list changed
  EXPECT_THROW(MakeRunPlan(Inputs(5), o, d), Error);
}

TEST(RunPlan, ResumeKeepsFailuresOfInputsNotRetried) {
  PlanOptions o;
  o.layout = Layout::kWebDataset;
  o.tar_shard_size = 2;
  o.resume = true;
  DiskState d;
  d.entries = {{"shard-000000.tar", false}};
  d.tar_of_id = {{"p0_000", "shard-000000.tar"}};
  d.done_ids = {"p0_000"};
  d.failures = {{{"path", "/in/p1.png"}, {"stage", "load"}},   // in complete tar 0: not retried, kept
                {{"path", "/in/p2.png"}, {"stage", "load"}},   // retried: dropped
                nlohmann::json("garbage")};
  const RunPlan p = MakeRunPlan(Inputs(3), o, d);
  ASSERT_EQ(p.kept_failures.size(), 1u);
  EXPECT_EQ(p.kept_failures[0]["path"], "/in/p1.png");
}

}  // namespace
}  // namespace fa
