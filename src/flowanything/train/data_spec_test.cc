#include "flowanything/train/data_spec.h"

#include <gtest/gtest.h>

#include "flowanything/util/error.h"

namespace fa::train {
namespace {

TEST(DataSpec, ParsesKindsWeightsAndBarePaths) {
  const auto v = ParseDataSpec("fa:out/set*2+kitti:/data/kitti+out/other+sintel-final:/d/Sintel*100");
  ASSERT_EQ(v.size(), 4u);
  EXPECT_EQ(v[0], (DataSpecItem{"fa", "out/set", 2}));
  EXPECT_EQ(v[1], (DataSpecItem{"kitti", "/data/kitti", 1}));
  EXPECT_EQ(v[2], (DataSpecItem{"fa", "out/other", 1}));
  EXPECT_EQ(v[3], (DataSpecItem{"sintel-final", "/d/Sintel", 100}));
  // Every kind is accepted.
  for (const char* k : {"fa", "generated", "chairs", "things", "things-clean", "sintel", "sintel-clean", "sintel-final",
                        "kitti", "hd1k", "spring"})
    EXPECT_EQ(ParseDataSpec(std::string(k) + ":/p")[0].kind, k);
  // A path that does not start with a kind name keeps its colon.
  EXPECT_EQ(ParseDataSpec("./a:b")[0], (DataSpecItem{"fa", "./a:b", 1}));
}

TEST(DataSpec, FormatRoundTrips) {
  for (const std::string spec : {"fa:out/set*2+kitti:/data/kitti", "chairs:/d/FlyingChairs_release",
                                 "things:/t*3+sintel:/s*100+hd1k:/h*5+generated:g"}) {
    const auto items = ParseDataSpec(spec);
    EXPECT_EQ(FormatDataSpec(items), spec);
    EXPECT_EQ(ParseDataSpec(FormatDataSpec(items)), items);
  }
  EXPECT_EQ(FormatDataSpec(ParseDataSpec("out/set*1")), "fa:out/set");
}

TEST(DataSpec, ErrorsNameTheItem) {
  auto error = [](const std::string& spec) -> std::string {
    try {
      ParseDataSpec(spec);
    } catch (const OptionError& e) {
      EXPECT_EQ(e.field(), "data");
      return e.what();
    }
    ADD_FAILURE() << "no error for " << spec;
    return "";
  };
  EXPECT_NE(error("kitti:/k+flying:/x").find("unknown kind 'flying'"), std::string::npos);
  EXPECT_NE(error("kitti:/k+flying:/x").find("flying:/x"), std::string::npos);
  EXPECT_NE(error("kitti:").find("empty path"), std::string::npos);
  EXPECT_NE(error("kitti:/k*0").find("weight"), std::string::npos);
  EXPECT_NE(error("kitti:/k*x").find("weight"), std::string::npos);
  EXPECT_NE(error("kitti:/k*-2").find("weight"), std::string::npos);
  EXPECT_NE(error("kitti:/k++fa:/x").find("empty item"), std::string::npos);
  EXPECT_NE(error("").find("empty"), std::string::npos);
}

}  // namespace
}  // namespace fa::train
