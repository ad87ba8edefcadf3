#include "flowanything/train/train_options.h"

#include <gtest/gtest.h>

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
