#include "flowanything/train/train_options.h"

#include <fstream>

#include <gtest/gtest.h>

#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fa::train {
namespace {

TrainOptions Valid() {
  TrainOptions o;
  o.data = "fa:out/set*2+kitti:/data/kitti";
  o.out = "run";
  return o;
}

TEST(TrainOptions, JsonRoundTripKeepsEveryField) {
  TrainOptions o = Valid();
  o.model = "sea-raft-s";
  o.init = "w.pth";
  o.steps = 77;
  o.batch = 3;
  o.crop_h = 136;
  o.crop_w = 264;
  o.lr = 3e-4;
  o.wd = 2e-5;
  o.clip = 0.5;
  o.gamma = 0.85;
  o.iters = 5;
  o.freeze_bn = "no";
  o.seed = 99;
  o.augment = false;
  o.checkpoint_every = 7;
  o.val = {{"sintel", "/d/Sintel"}, {"generated", "set"}};
  TrainOptions back;
  FromJson(ToJson(o), &back);
  EXPECT_EQ(ToJson(back).dump(), ToJson(o).dump());
  EXPECT_EQ(back.crop_w, 264);
  EXPECT_EQ(back.val[0].kind, "sintel");
  EXPECT_FALSE(back.augment);
}

TEST(TrainOptions, ConfigErrorsNameTheField) {
  TrainOptions o;
  try {
    FromJson(nlohmann::json{{"lrr", 1}}, &o);
    FAIL();
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "config");
    EXPECT_NE(std::string(e.what()).find("lrr"), std::string::npos);
  }
  EXPECT_THROW(FromJson(nlohmann::json{{"steps", "ten"}}, &o), OptionError);
  EXPECT_THROW(FromJson(nlohmann::json{{"crop", {1}}}, &o), OptionError);
}

TEST(TrainOptions, CheckRejectsOutOfRange) {
  Valid().Check();
  auto field_of = [](TrainOptions o) {
    try {
      o.Check();
    } catch (const OptionError& e) {
      return e.field();
    }
    return std::string("none");
  };
  TrainOptions o = Valid();
  o.lr = std::nan("");
  EXPECT_EQ(field_of(o), "lr");
  o = Valid();
  o.crop_h = 130;
  EXPECT_EQ(field_of(o), "crop");
  o = Valid();
  o.batch = 0;
  EXPECT_EQ(field_of(o), "batch");
  o = Valid();
  o.freeze_bn = "maybe";
  EXPECT_EQ(field_of(o), "freeze_bn");
  o = Valid();
  o.data = "bogus:/x";
  EXPECT_EQ(field_of(o), "data");
}

// A SEA-RAFT training config (the official config/train/*.json schema; values of our own) brings
// its training fields; a field the user set (--config or a flag) is kept.
TEST(TrainOptions, SeaRaftTrainingConfigSetsItsTrainingFields) {
  const std::string cfg = fa::testing::MakeTempDir("searaft_cfg") + "/stage-S.json";
  std::ofstream(cfg) << R"({"name": "stage-S", "pretrain": "resnet18", "iters": 3, "use_var": true,
      "image_size": [132, 164], "scale": 0, "batch_size": 12, "epsilon": 1e-7, "lr": 3e-4,
      "wdecay": 2e-5, "clip": 0.5, "gamma": 0.7, "num_steps": 4321, "restore_ckpt": null})";
  TrainOptions o = Valid();
  o.model = cfg;
  const std::string note = ApplyModelDefaults({}, &o);
  EXPECT_DOUBLE_EQ(o.gamma, 0.7);
  EXPECT_DOUBLE_EQ(o.lr, 3e-4);
  EXPECT_DOUBLE_EQ(o.wd, 2e-5);
  EXPECT_DOUBLE_EQ(o.clip, 0.5);
  EXPECT_DOUBLE_EQ(o.epsilon, 1e-7);
  EXPECT_EQ(o.batch, 12);
  EXPECT_EQ(o.steps, 4321);
  EXPECT_EQ(o.iters, 3);
  EXPECT_EQ(o.crop_h, 132);
  EXPECT_EQ(o.crop_w, 164);
  EXPECT_NE(note.find("gamma 0.7"), std::string::npos) << note;
  EXPECT_NE(note.find("crop 132x164"), std::string::npos) << note;
  EXPECT_NO_THROW(o.Check());  // 132x164 is no multiple of 8: fine for SEA-RAFT, which pads

  // Fields the user gave win over the file.
  TrainOptions k = Valid();
  k.model = cfg;
  k.lr = 1e-3;
  k.crop_h = 256;
  ApplyModelDefaults({"lr", "crop"}, &k);
  EXPECT_DOUBLE_EQ(k.lr, 1e-3);
  EXPECT_EQ(k.crop_h, 256);
  EXPECT_EQ(k.crop_w, 496);
  EXPECT_DOUBLE_EQ(k.gamma, 0.7);

  // A field of the wrong type is an error naming the file and the field.
  std::ofstream(cfg) << R"({"gamma": "high"})";
  try {
    ApplyModelDefaults({}, &o);
    ADD_FAILURE() << "a string gamma was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("stage-S.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("gamma"), std::string::npos) << e.what();
  }
}

// The presets: SEA-RAFT's gamma is 0.85 unless given; RAFT keeps 0.8; RAFT needs multiples of 8.
TEST(TrainOptions, ModelDefaultGammaAndCropRule) {
  TrainOptions o = Valid();
  o.model = "sea-raft-m";
  EXPECT_EQ(ApplyModelDefaults({}, &o), "gamma 0.85");
  EXPECT_DOUBLE_EQ(o.gamma, 0.85);
  o.gamma = 0.9;
  EXPECT_EQ(ApplyModelDefaults({"gamma"}, &o), "");
  EXPECT_DOUBLE_EQ(o.gamma, 0.9);
  for (const char* raft : {"raft", "raft-small"}) {
    TrainOptions r = Valid();
    r.model = raft;
    EXPECT_EQ(ApplyModelDefaults({}, &r), "");
    EXPECT_DOUBLE_EQ(r.gamma, 0.8);
    r.crop_h = 132;
    EXPECT_THROW(r.Check(), OptionError);
  }
  EXPECT_TRUE(IsSeaRaftModel("SEA_RAFT_S"));
  EXPECT_FALSE(IsSeaRaftModel("raft"));
}

// FlowFormer++ starts from its configs/things.py stage; given fields win; its names in any case.
TEST(TrainOptions, FlowFormerTakesItsThingsStage) {
  TrainOptions o = Valid();
  o.model = "FlowFormer++";
  o.lr = 1e-3;
  o.wd = 0.5;
  o.batch = 1;
  const std::string note = ApplyModelDefaults({"lr"}, &o);
  EXPECT_EQ(o.crop_h, 432);
  EXPECT_EQ(o.crop_w, 960);
  EXPECT_EQ(o.batch, 6);
  EXPECT_DOUBLE_EQ(o.wd, 1e-4);
  EXPECT_DOUBLE_EQ(o.lr, 1e-3);  // given: kept
  EXPECT_DOUBLE_EQ(o.epsilon, 1e-8);
  EXPECT_DOUBLE_EQ(o.gamma, 0.8);
  EXPECT_NE(note.find("crop 432x960"), std::string::npos) << note;
  EXPECT_EQ(note.find("lr"), std::string::npos) << note;
  TrainOptions k = Valid();
  k.model = "flowformerpp";
  k.crop_h = 288;
  ApplyModelDefaults({"crop"}, &k);
  EXPECT_EQ(k.crop_h, 288);
  EXPECT_TRUE(IsFlowFormerModel("flowformer_pp"));
  EXPECT_FALSE(IsFlowFormerModel("raft"));
  EXPECT_FALSE(IsSeaRaftModel("flowformer++"));
  k.crop_w = 964;
  EXPECT_THROW(k.Check(), OptionError);  // multiples of 8, as RAFT
}

TEST(TrainOptions, ValidationSetSyntax) {
  EXPECT_EQ(ParseValidationSet("kitti:/d/k").kind, "kitti");
  EXPECT_EQ(ParseValidationSet("kitti:/d/k").path, "/d/k");
  EXPECT_EQ(ParseValidationSet("out/set").kind, "generated");
  EXPECT_EQ(ParseValidationSet("C:/x").path, "C:/x");  // a one-letter prefix: a path
  EXPECT_THROW(ParseValidationSet("things:/d/t"), OptionError);  // a mistyped kind is not a folder
  EXPECT_THROW(ParseValidationSet("sintel-final:/d/s"), OptionError);
}

}  // namespace
}  // namespace fa::train
