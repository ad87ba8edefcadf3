// The sinks' order: manifest lines (and tar members) in the run's order whatever order samples
// finish in, and, behind one slow sample, at most kMaxHeld held back.
#include "flowanything/controllers/sample_sink.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/testing/test_data.h"

namespace fa {
namespace {

EncodedSample Sample(long ordinal) {
  EncodedSample s;
  s.id = std::to_string(ordinal);
  s.id.insert(0, 1, 's');
  s.line = {{"id", s.id}, {"ordinal", ordinal}};
  return s;
}

std::vector<long> Ordinals(const std::string& path) {
  std::vector<long> out;
  for (const auto& j : ReadManifestFile(path)) out.push_back(j.at("ordinal").get<long>());
  return out;
}

TEST(DirectorySink, LinesComeInTheRunsOrderWhateverOrderSamplesFinishIn) {
  const std::string dir = testing::MakeTempDir("sink-order");
  const std::string path = dir + "/manifest.jsonl";
  Manifest manifest(path, false);
  DirectorySink sink(dir, WriterOptions{}, &manifest, {0, 1, 2, 3, 4, 5});
  for (long o : {4L, 2L, 5L}) sink.Put(o, Sample(o));
  EXPECT_TRUE(Ordinals(path).empty()) << "0 is not done: nothing may be appended";
  sink.Fail(1);
  sink.Put(0, Sample(0));
  EXPECT_EQ(Ordinals(path), (std::vector<long>{0, 2}));  // 1 failed; 3 is still missing
  sink.Put(3, Sample(3));
  sink.Flush();
  EXPECT_EQ(Ordinals(path), (std::vector<long>{0, 2, 3, 4, 5}));
  EXPECT_TRUE(std::filesystem::is_directory(dir + "/s4")) << "files are written at once";
}

TEST(DirectorySink, BehindOneSlowSampleAtMostKMaxHeldLinesWait) {
  const std::string dir = testing::MakeTempDir("sink-held");
  const std::string path = dir + "/manifest.jsonl";
  Manifest manifest(path, false);
  std::vector<long> expected;
  for (long o = 0; o < 200; ++o) expected.push_back(o);
  DirectorySink sink(dir, WriterOptions{}, &manifest, expected);
  for (long o = 1; o < 200; ++o) {
    sink.Put(o, Sample(o));
    EXPECT_LE(static_cast<long>(o - Ordinals(path).size()), 65) << "held back after " << o;
  }
  sink.Put(0, Sample(0));
  sink.Flush();
  std::vector<long> got = Ordinals(path);
  std::sort(got.begin(), got.end());
  EXPECT_EQ(got, expected) << "every line once";
}

EncodedSample TarSample(long ordinal) {
  EncodedSample s = Sample(ordinal);
  s.files.push_back({"img1", s.id + ".img1.png", std::vector<unsigned char>(10 + ordinal, static_cast<unsigned char>(ordinal))});
  return s;
}

RunPlan TarPlan(long total, int tar_size) {
  RunPlan plan;
  plan.total = total;
  plan.tar_shard_size = tar_size;
  return plan;
}

std::vector<std::string> Members(const std::string& tar) {
  std::vector<std::string> out;
  for (const TarMember& m : ListTar(tar)) out.push_back(m.name);
  return out;
}

// Tars of 3: samples 0-2 in tar 0, 3-5 in tar 1, 6 in tar 2. Members go in ordinal order and
// tars' lines in tar order, whatever order workers finish in.
TEST(TarShardSink, MembersAndLinesComeInTheRunsOrder) {
  const std::string dir = testing::MakeTempDir("tar-order"), path = dir + "/manifest.jsonl";
  Manifest manifest(path, false);
  const RunPlan plan = TarPlan(7, 3);
  TarShardSink sink(dir, plan, &manifest, {0, 1, 2, 3, 4, 5, 6});
  for (long o : {5L, 3L, 4L}) sink.Put(o, TarSample(o));
  EXPECT_TRUE(std::filesystem::exists(dir + "/" + plan.TarName(1))) << "tar 1 is complete";
  EXPECT_TRUE(Ordinals(path).empty()) << "tar 0 is not: tar 1's lines wait";
  sink.Put(2, TarSample(2));
  sink.Fail(1);
  sink.Put(6, TarSample(6));
  EXPECT_TRUE(Ordinals(path).empty());
  sink.Put(0, TarSample(0));
  EXPECT_EQ(Ordinals(path), (std::vector<long>{0, 2, 3, 4, 5, 6}));
  EXPECT_EQ(Members(dir + "/" + plan.TarName(0)), (std::vector<std::string>{"s0.img1.png", "s0.json", "s2.img1.png", "s2.json"}));
  EXPECT_EQ(Members(dir + "/" + plan.TarName(1)),
            (std::vector<std::string>{"s3.img1.png", "s3.json", "s4.img1.png", "s4.json", "s5.img1.png", "s5.json"}));
  for (const TarMember& m : ListTar(dir + "/" + plan.TarName(1))) {
    if (m.name == "s4.img1.png") {
      EXPECT_EQ(m.size, 14) << "the member's own bytes";
    }
  }
}

// Behind one slow sample, a tar holds at most kMaxHeld samples' bytes; every sample still goes
// in once, and the lines in ordinal order.
TEST(TarShardSink, BehindOneSlowSampleAtMostKMaxHeldWait) {
  const std::string dir = testing::MakeTempDir("tar-held"), path = dir + "/manifest.jsonl";
  Manifest manifest(path, false);
  const RunPlan plan = TarPlan(40, 40);
  std::vector<long> expected;
  for (long o = 0; o < 40; ++o) expected.push_back(o);
  TarShardSink sink(dir, plan, &manifest, expected);
  for (long o = 1; o < 40; ++o) sink.Put(o, TarSample(o));
  EXPECT_FALSE(std::filesystem::exists(dir + "/" + plan.TarName(0)));
  // Written already (out of order): all but at most kMaxHeld (8) of the 39.
  EXPECT_GE(Members(dir + "/" + plan.TarName(0) + ".partial").size(), 2u * (39 - 9));
  sink.Put(0, TarSample(0));
  EXPECT_EQ(Ordinals(path), expected) << "lines in ordinal order even so";
  std::vector<std::string> names = Members(dir + "/" + plan.TarName(0));
  EXPECT_EQ(names.size(), 80u);
  std::sort(names.begin(), names.end());
  EXPECT_EQ(std::unique(names.begin(), names.end()), names.end()) << "every member once";
}

}  // namespace
}  // namespace fa
