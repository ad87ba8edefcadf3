#include "flowanything/train/run_files.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fa::train {
namespace {

TEST(RunFiles, TrainLineRoundTripsWithNaNAsNullAndIntegersAsIntegers) {
  TrainLogLine a;
  a.step = 7;
  a.loss = NAN;  // the trainer could not compute it
  a.epe = 2.5;
  a.px1 = 0.25;
  a.px3 = 0.5;
  a.px5 = 0.75;
  a.lr = 1e-4;
  a.grad_norm = 3;
  a.s_per_step = 0.5;
  a.samples_per_s = 12;
  a.skipped = 4;
  a.time = 3.5;
  a.update_skipped = true;
  const nlohmann::json j = a.ToJson();
  EXPECT_NE(j.dump().find("\"loss\":null"), std::string::npos) << j.dump();
  EXPECT_TRUE(j["skipped"].is_number_integer());
  EXPECT_EQ(j["kind"], "train");
  EXPECT_EQ(j["1px"], 0.25);
  const TrainLogLine b = TrainLogLine::FromJson(nlohmann::json::parse(j.dump()));
  EXPECT_EQ(b.step, 7);
  EXPECT_TRUE(std::isnan(b.loss));
  for (const auto& f : TrainLogLine::Fields())
    if (f.member != &TrainLogLine::loss) {
      EXPECT_EQ(b.*f.member, a.*f.member) << f.name;
    }
  EXPECT_TRUE(b.update_skipped);
  EXPECT_FALSE(TrainLogLine{}.ToJson().contains("update_skipped"));
}

TEST(RunFiles, MissingFieldsReadAsNaNAndOtherKindsAreRefused) {
  const TrainLogLine t = TrainLogLine::FromJson({{"kind", "train"}, {"step", 3}, {"loss", 1.5}});
  EXPECT_EQ(t.loss, 1.5);
  EXPECT_TRUE(std::isnan(t.grad_norm));
  EXPECT_TRUE(std::isnan(t.skipped));
  const ValLogLine v = ValLogLine::FromJson({{"kind", "val"}, {"step", 4}, {"epe", 2}});
  EXPECT_EQ(v.set, "val");
  EXPECT_EQ(v.epe, 2);
  EXPECT_TRUE(std::isnan(v.fl));
  EXPECT_THROW(TrainLogLine::FromJson({{"kind", "val"}, {"step", 4}}), std::invalid_argument);
  EXPECT_THROW(ValLogLine::FromJson({{"kind", "val"}}), std::invalid_argument);
  EXPECT_EQ(LogLineKind({{"kind", "other"}, {"step", 1}}), "other");
  EXPECT_FALSE(LogLineKind(nlohmann::json::array()).has_value());
  EXPECT_FALSE(LogLineKind({{"kind", "train"}, {"step", "1"}}).has_value());
}

TEST(RunFiles, ValLineRoundTrips) {
  ValLogLine a;
  a.step = 100;
  a.set = "kitti:/data/KITTI";
  a.epe = 5.5;
  a.px1 = 0.1;
  a.px3 = 0.2;
  a.px5 = 0.3;
  a.fl = 17.5;
  a.pairs = 200;
  a.iters = 24;
  const nlohmann::json j = a.ToJson();
  EXPECT_TRUE(j["pairs"].is_number_integer());
  EXPECT_TRUE(j["iters"].is_number_integer());
  const ValLogLine b = ValLogLine::FromJson(nlohmann::json::parse(j.dump()));
  EXPECT_EQ(b.set, a.set);
  EXPECT_EQ(b.step, a.step);
  for (const auto& f : ValLogLine::Fields()) EXPECT_EQ(b.*f.member, a.*f.member) << f.name;
}

TEST(RunFiles, CheckpointStateRoundTripsAndOtherFormatsAreRefused) {
  CheckpointState a;
  a.step = 5000;
  a.model = "sea-raft-s";
  a.lr_next = 2.5e-5;
  a.schedule_total = 10100;
  a.samples_seen = 40000;
  a.skipped = 3;
  a.world_size = 4;
  const CheckpointState b = CheckpointState::FromJson(nlohmann::json::parse(a.ToJson().dump()));
  EXPECT_EQ(b.step, a.step);
  EXPECT_EQ(b.model, a.model);
  EXPECT_EQ(b.lr_next, a.lr_next);
  EXPECT_EQ(b.schedule_total, a.schedule_total);
  EXPECT_EQ(b.samples_seen, a.samples_seen);
  EXPECT_EQ(b.skipped, a.skipped);
  EXPECT_EQ(b.world_size, a.world_size);
  nlohmann::json other = a.ToJson();
  other["format"] = 2;
  EXPECT_THROW(CheckpointState::FromJson(other), std::invalid_argument);
  other = a.ToJson();
  other.erase("step");
  EXPECT_THROW(CheckpointState::FromJson(other), std::invalid_argument);
}

TEST(RunFiles, Paths) {
  EXPECT_EQ(CheckpointName(1000), "step_00001000");
  EXPECT_EQ(RunLogPath("/r"), "/r/log.jsonl");
  EXPECT_EQ(RunFinalWeightsPath("/r"), "/r/final.pth");
}

}  // namespace
}  // namespace fa::train
