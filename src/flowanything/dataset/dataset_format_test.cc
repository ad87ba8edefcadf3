// The dataset format's one owner: layout paths, manifest records to and from JSON, JSON lines.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <filesystem>

#include "flowanything/dataset/dataset_reader.h"
#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/layout.h"
#include "flowanything/dataset/manifest.h"
#include "flowanything/dataset/manifest_record.h"
#include "flowanything/dataset/sample.h"
#include "flowanything/io/file.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

TEST(DatasetLayout, PathsOfEveryLayout) {
  EXPECT_EQ(SampleId("a.b", 7), "a.b_007");
  EXPECT_EQ(DatasetLayout(Layout::kSamples).RelPath("x_000", "img1", ".png"), "x_000/img1.png");
  EXPECT_EQ(DatasetLayout(Layout::kFlat).RelPath("x_000", "img1", ".png"), "image_1/x_000.png");
  EXPECT_EQ(DatasetLayout(Layout::kFlat).RelPath("x_000", "depth2", ".pfm"), "depth_2/x_000.pfm");
  EXPECT_EQ(DatasetLayout(Layout::kFlat).RelPath("x_000", "hole", ".png"), "hole/x_000.png");
  EXPECT_EQ(DatasetLayout(Layout::kWebDataset).RelPath("a.b_000", "flow", ".flo"), "a_b_000.flow.flo");
  EXPECT_EQ(DatasetLayout::SampleIdOfName("a_000.png.partial"), "a_000");
  EXPECT_EQ(DatasetLayout::SampleIdOfName("a_000"), "a_000");
  EXPECT_EQ(ParseLayout("flat"), Layout::kFlat);
  EXPECT_STREQ(LayoutName(ParseLayout("webdataset")), "webdataset");
  try {
    ParseLayout("zip");
    FAIL();
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "layout");
  }
}

ManifestRecord Example() {
  ManifestRecord r;
  r.id = "cat_001";
  r.source = "photos/cat.png";
  r.depth = "model:x";
  r.depth_kind = "inverse";
  r.seed = 18446744073709551557ull;  // needs all 64 bits
  r.pair = 1;
  r.width = 640;
  r.height = 480;
  r.intrinsics = {500.5, 501.25, 319.5, 239.5};
  r.motion = Rigid3::FromEuler(0.1, -0.2, 0.3, 0.01, 0.02, -0.03);
  r.planes = 64;
  r.disparity_min = 0.1;
  r.disparity_max = 1.0;
  r.files = {{"img1", "cat_001/img1.png"}, {"flow", "cat_001/flow.flo"}};
  r.objects = 1;
  r.segments.push_back({0, 0, 1000, r.motion, std::nullopt});
  r.segments.push_back({1, 3, 200, Rigid3::FromEuler(0, 0, 0.5, 0, 0, 0), Rigid3::FromEuler(0, 0, 0.2, 0, 0, 0)});
  r.stats = {1.5, 9.25, 0.125, 0.0625};
  r.extra = {{"future_field", {1, 2}}};
  return r;
}

TEST(ManifestRecord, JsonRoundTripIsExact) {
  const ManifestRecord r = Example();
  const nlohmann::json j = r.ToJson();
  const ManifestRecord back = ManifestRecord::FromJson(nlohmann::json::parse(JsonLineText(j)), "test");
  EXPECT_EQ(back.ToJson(), j);
  EXPECT_EQ(back.seed, r.seed);
  EXPECT_EQ(back.motion.R, r.motion.R);
  ASSERT_TRUE(back.segments[1].own.has_value());
  EXPECT_EQ(back.segments[1].own->t, r.segments[1].own->t);
  EXPECT_FALSE(back.segments[0].own.has_value());
  EXPECT_EQ(back.extra["future_field"], nlohmann::json({1, 2}));
  EXPECT_EQ(j["disparity_range"], nlohmann::json({0.1, 1.0}));
  EXPECT_FALSE(j.contains("shard"));
}

TEST(ManifestRecord, WrongTypesNameTheLineAndField) {
  const nlohmann::json good = Example().ToJson();
  struct Case {
    const char* field;
    nlohmann::json value;
  };
  for (const Case& c : {Case{"width", "640"}, Case{"seed", -1.5}, Case{"R", {1, 2}}, Case{"files", "x"},
                        Case{"id", 5}, Case{"stats", {{"flow_mean", "a"}}}, Case{"segments", {{{"label", "x"}}}}}) {
    nlohmann::json j = good;
    j[c.field] = c.value;
    try {
      ManifestRecord::FromJson(j, "m.jsonl: line 4");
      FAIL() << c.field << " accepted";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("m.jsonl: line 4"), std::string::npos) << m;
      EXPECT_NE(m.find(c.field), std::string::npos) << m;
    }
  }
  nlohmann::json no_files = good;
  no_files.erase("files");
  EXPECT_THROW(ManifestRecord::FromJson(no_files, "w"), Error);
}

TEST(JsonLines, StrictAndLenientReadersAndAtomicWriter) {
  const std::string dir = testing::MakeTempDir("jsonl");
  const std::string path = dir + "/a.jsonl";
  {
    JsonLinesFile f(path, {{{"files", nlohmann::json::object()}, {"id", "a"}}});
    f.Append({{"files", nlohmann::json::object()}, {"id", "b"}});
    EXPECT_EQ(f.lines(), 2);
  }
  std::string text(reinterpret_cast<const char*>(ReadFileBytes(path).data()), ReadFileBytes(path).size());
  EXPECT_EQ(text, "{\"files\":{},\"id\":\"a\"}\n{\"files\":{},\"id\":\"b\"}\n");
  // A kill in the middle of a line: lenient drops it, strict names it.
  text += "{\"id\":\"c";
  WriteFileBytes(path, text.data(), text.size());
  EXPECT_EQ(ReadJsonLines(path, JsonLinesMode::kLenient).size(), 2u);
  try {
    ReadJsonLines(path, JsonLinesMode::kStrict);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("line 3"), std::string::npos) << e.what();
  }
  // Resume keeps the complete lines only; appends start on a fresh line.
  {
    Manifest m(path, /*resume=*/true);
    EXPECT_TRUE(m.Done("b"));
    EXPECT_FALSE(m.Done("c"));
    m.Append({{"id", "c"}, {"files", nlohmann::json::object()}});
  }
  ASSERT_EQ(ReadJsonLines(path, JsonLinesMode::kStrict).size(), 3u);
  // A lazy file is made only on the first line.
  const std::string lazy = dir + "/lazy.jsonl";
  {
    JsonLinesFile f(lazy, {}, /*lazy=*/true);
    EXPECT_FALSE(std::filesystem::exists(lazy));
    f.Append({{"x", 1}});
  }
  EXPECT_EQ(ReadJsonLines(lazy, JsonLinesMode::kStrict).size(), 1u);
  // Invalid UTF-8 in a name is written (replaced), not thrown on.
  EXPECT_NO_THROW(JsonLineText({{"path", std::string("a\xff.png")}}));
}

// Paths in a manifest resolve inside the dataset folder or are refused, naming the line.
TEST(DatasetReader, PathsOutsideTheFolderAreRefused) {
  const std::string dir = testing::MakeTempDir("traversal");
  std::filesystem::create_directories(dir + "/set/a");
  WriteFileBytes(dir + "/secret.png", std::vector<unsigned char>{1, 2, 3});
  std::filesystem::create_symlink(dir + "/secret.png", dir + "/set/a/link.png");
  EXPECT_EQ(ResolveInside(dir + "/set", "a/img1.png", "w"), dir + "/set/a/img1.png");
  for (const char* bad : {"../secret.png", "/etc/passwd", "a/../../secret.png", "a/link.png"}) {
    try {
      ResolveInside(dir + "/set", bad, "m.jsonl: line 2");
      FAIL() << bad << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("m.jsonl: line 2"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace fa

namespace fa {
namespace {

// The manifest's flow statistics, against std::hypot summed in scan order: exact, over flows from
// tiny to huge and with invalid, occluded and hole pixels.
TEST(PairStats, ExactAgainstHypot) {
  cv::RNG rng(11);
  for (double scale : {1e-30, 1e-3, 1.0, 300.0, 1e30}) {
    cv::Mat2f flow(37, 53);
    rng.fill(flow, cv::RNG::NORMAL, 0, scale);
    cv::Mat1b valid(flow.size()), occ(flow.size()), hole(flow.size());
    rng.fill(valid, cv::RNG::UNIFORM, 0, 2);
    rng.fill(occ, cv::RNG::UNIFORM, 0, 2);
    rng.fill(hole, cv::RNG::UNIFORM, 0, 2);
    double sum = 0, max = 0;
    long n = 0, n_occ = 0;
    for (int y = 0; y < flow.rows; ++y)
      for (int x = 0; x < flow.cols; ++x) {
        if (!valid(y, x)) continue;
        const double m = std::hypot(flow(y, x)[0], flow(y, x)[1]);
        sum += m;
        max = std::max(max, m);
        ++n;
        n_occ += occ(y, x) != 0;
      }
    const PairStats s = ComputeStats(flow, valid, occ, hole);
    EXPECT_EQ(s.flow_mean, sum / n) << scale;
    if (scale == 1.0) {
      // A non-finite flow at an invalid pixel changes nothing; at a valid one, inf makes the mean and
      // maximum inf (even beside NaN), and NaN alone makes the mean NaN and leaves the maximum.
      cv::Mat2f odd = flow.clone();
      const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
      cv::Point off(-1, -1), on(-1, -1);
      for (int i = 0; i < static_cast<int>(valid.total()) && (off.x < 0 || on.x < 0); ++i)
        (valid(i / valid.cols, i % valid.cols) ? on : off) = cv::Point(i % valid.cols, i / valid.cols);
      odd(off) = cv::Vec2f(nan, inf);
      const PairStats same = ComputeStats(odd, valid, occ, hole);
      EXPECT_EQ(same.flow_mean, s.flow_mean);
      EXPECT_EQ(same.flow_max, s.flow_max);
      odd(on) = cv::Vec2f(nan, -inf);  // hypot: inf (the square root of inf + NaN would be NaN)
      EXPECT_EQ(ComputeStats(odd, valid, occ, hole).flow_mean, inf);
      EXPECT_EQ(ComputeStats(odd, valid, occ, hole).flow_max, inf);
      odd(on) = cv::Vec2f(nan, 1.f);
      EXPECT_TRUE(std::isnan(ComputeStats(odd, valid, occ, hole).flow_mean));
      double max_without = 0;
      for (int y = 0; y < flow.rows; ++y)
        for (int x = 0; x < flow.cols; ++x)
          if (valid(y, x) && cv::Point(x, y) != on) max_without = std::max(max_without, double(std::hypot(flow(y, x)[0], flow(y, x)[1])));
      EXPECT_EQ(ComputeStats(odd, valid, occ, hole).flow_max, max_without);
    }
    EXPECT_EQ(s.flow_max, max) << scale;
    EXPECT_EQ(s.occluded_fraction, static_cast<double>(n_occ) / n) << scale;
    EXPECT_EQ(s.hole_fraction, cv::countNonZero(hole) / static_cast<double>(hole.total())) << scale;
  }
}

}  // namespace
}  // namespace fa
