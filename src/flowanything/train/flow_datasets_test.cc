// The dataset readers on tiny folders built here, one per kind and per generated layout: pair order,
// flow values, valid masks, RGB order, and the errors of broken files.
#include "flowanything/train/flow_datasets.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/sample_writer.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/train/train_test_helpers.h"
#include "flowanything/train/training_data.h"
#include "flowanything/util/error.h"

namespace fa::train {
namespace {

using testing::MakeDirs;
constexpr int kW = 24, kH = 16;

// An image whose pixels encode `tag` (in RGB order: R = tag, G = x, B = y), written as a BGR PNG.
cv::Mat3b TaggedRgb(int tag, int w = kW, int h = kH) {
  cv::Mat3b rgb(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) rgb(y, x) = cv::Vec3b(static_cast<uchar>(tag), static_cast<uchar>(x), static_cast<uchar>(y));
  return rgb;
}
void WriteTaggedPng(const std::string& path, int tag, int w = kW, int h = kH) {
  cv::Mat3b bgr;
  cv::cvtColor(TaggedRgb(tag, w, h), bgr, cv::COLOR_RGB2BGR);
  MakeDirs(std::filesystem::path(path).parent_path().string());
  WritePng(path, bgr);
}
int TagOf(const cv::Mat3b& rgb) { return rgb(0, 0)[0]; }
cv::Mat2f ConstFlow(float u, float v, int w = kW, int h = kH) { return cv::Mat2f(h, w, cv::Vec2f(u, v)); }
void WriteFlow(const std::string& path, const cv::Mat2f& flow, const cv::Mat1b& valid = cv::Mat1b()) {
  MakeDirs(std::filesystem::path(path).parent_path().string());
  WriteFlowFile(path, flow, valid);
}

// Loads every sample and returns (tag1, tag2, u) per sample.
std::vector<std::array<int, 3>> Tags(const std::vector<SampleRef>& refs) {
  std::vector<std::array<int, 3>> out;
  for (const SampleRef& r : refs) {
    const RawSample s = LoadRawSample(r);
    EXPECT_EQ(s.img1.size(), s.flow.size());
    out.push_back({TagOf(s.img1), TagOf(s.img2), static_cast<int>(std::lround(s.flow(0, 0)[0]))});
  }
  return out;
}

TEST(Datasets, ChairsPpmPairsAndTrainSplit) {
  const std::string root = fa::testing::MakeTempDir("chairs") + "/FlyingChairs_release";
  MakeDirs(root + "/data");
  for (int i = 1; i <= 3; ++i) {
    char id[8];
    std::snprintf(id, sizeof id, "%05d", i);
    WriteFileBytes(root + "/data/" + id + "_img1.ppm", testing::PpmBytes(TaggedRgb(10 * i)));
    WriteFileBytes(root + "/data/" + id + "_img2.ppm", testing::PpmBytes(TaggedRgb(10 * i + 1)));
    WriteFlo(root + "/data/" + id + "_flow.flo", ConstFlow(static_cast<float>(i), 0.5f));
  }
  // Without a split file: all three.
  EXPECT_EQ(Tags(ListSamples("chairs", root)), (std::vector<std::array<int, 3>>{{10, 11, 1}, {20, 21, 2}, {30, 31, 3}}));
  {
    std::ofstream(root + "/chairs_split.txt") << "1\n2\n1\n";
  }
  const auto refs = ListSamples("chairs", root + "/data");  // the data folder itself works too
  EXPECT_EQ(Tags(refs), (std::vector<std::array<int, 3>>{{10, 11, 1}, {30, 31, 3}}));
  const RawSample s = LoadRawSample(refs[0]);
  EXPECT_EQ(s.img1(3, 5), cv::Vec3b(10, 5, 3));  // PPM is RGB and stays RGB
  EXPECT_FLOAT_EQ(s.flow(2, 2)[1], 0.5f);
  EXPECT_EQ(cv::countNonZero(s.valid), kW * kH);
  EXPECT_FALSE(s.sparse);
  // A split of the wrong length is an error naming the folder.
  { std::ofstream(root + "/chairs_split.txt") << "1\n2\n"; }
  EXPECT_THROW(ListSamples("chairs", root), Error);
}

// The official FlyingChairs_release download names its split FlyingChairs_train_val.txt (RAFT's
// repository: chairs_split.txt). Either selects the training pairs; with neither, all pairs are
// used and the listing says so.
TEST(Datasets, ChairsSplitUnderTheDownloadsNameAndAWarningWithout) {
  const std::string root = fa::testing::MakeTempDir("chairs_dl") + "/FlyingChairs_release";
  MakeDirs(root + "/data");
  for (int i = 1; i <= 4; ++i) {
    char id[8];
    std::snprintf(id, sizeof id, "%05d", i);
    WriteFileBytes(root + "/data/" + id + "_img1.ppm", testing::PpmBytes(TaggedRgb(10 * i)));
    WriteFileBytes(root + "/data/" + id + "_img2.ppm", testing::PpmBytes(TaggedRgb(10 * i + 1)));
    WriteFlo(root + "/data/" + id + "_flow.flo", ConstFlow(static_cast<float>(i), 0));
  }
  std::vector<std::string> notes;
  EXPECT_EQ(ListSamples("chairs", root, &notes).size(), 4u);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_NE(notes[0].find("FlyingChairs_train_val.txt"), std::string::npos) << notes[0];
  EXPECT_NE(notes[0].find("validation"), std::string::npos) << notes[0];
  {  // and the training stream hands the warning on (the trainer prints it)
    TrainingDataOptions o;
    o.spec = "chairs:" + root;
    EXPECT_EQ(TrainingData(o).Notes(), notes);
  }

  { std::ofstream(root + "/FlyingChairs_train_val.txt") << "1\n2\n2\n1\n"; }
  for (const std::string& r : {root, root + "/data", root + "/data/"}) {  // ROOT or its data/ folder
    notes.clear();
    EXPECT_EQ(Tags(ListSamples("chairs", r, &notes)), (std::vector<std::array<int, 3>>{{10, 11, 1}, {40, 41, 4}})) << r;
    EXPECT_TRUE(notes.empty()) << r << ": " << notes[0];
  }
  // Of the wrong length, it is an error that names it.
  { std::ofstream(root + "/FlyingChairs_train_val.txt") << "1\n2\n"; }
  try {
    ListSamples("chairs", root);
    ADD_FAILURE() << "a split of 2 lines for 4 pairs was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("FlyingChairs_train_val.txt"), std::string::npos) << e.what();
  }
}

TEST(Datasets, ThingsFutureAndPastPairs) {
  const std::string root = fa::testing::MakeTempDir("things");
  for (const std::string pass : {"frames_cleanpass", "frames_finalpass"})
    for (int i = 6; i <= 8; ++i)
      WriteTaggedPng(root + "/" + pass + "/TRAIN/A/0000/left/000" + std::to_string(i) + ".png", (pass[7] == 'c' ? 0 : 100) + i);
  for (int i = 6; i <= 8; ++i) {
    const std::string n = "000" + std::to_string(i);
    WriteFlow(root + "/optical_flow/TRAIN/A/0000/into_future/left/OpticalFlowIntoFuture_" + n + "_L.pfm", ConstFlow(i, 0));
    WriteFlow(root + "/optical_flow/TRAIN/A/0000/into_past/left/OpticalFlowIntoPast_" + n + "_L.pfm", ConstFlow(-i, 0));
  }
  // RAFT FlyingThings3D: into_future (i, i+1) with flow i, into_past (i+1, i) with flow i+1.
  const std::vector<std::array<int, 3>> clean = {{6, 7, 6}, {7, 8, 7}, {7, 6, -7}, {8, 7, -8}};
  EXPECT_EQ(Tags(ListSamples("things-clean", root)), clean);
  std::vector<std::array<int, 3>> both = clean;
  for (auto t : clean) both.push_back({t[0] + 100, t[1] + 100, t[2]});
  const auto refs = ListSamples("things", root);
  EXPECT_EQ(Tags(refs), both);
  EXPECT_EQ(refs[0].dataset, "things");
}

TEST(Datasets, SintelPassesAndRoots) {
  const std::string root = fa::testing::MakeTempDir("sintel");
  for (const std::string pass : {"clean", "final"})
    for (int i = 1; i <= 3; ++i)
      WriteTaggedPng(root + "/training/" + pass + "/alley_1/frame_000" + std::to_string(i) + ".png", (pass == "clean" ? 0 : 50) + i);
  for (int i = 1; i <= 2; ++i) WriteFlow(root + "/training/flow/alley_1/frame_000" + std::to_string(i) + ".flo", ConstFlow(i, 0));
  EXPECT_EQ(Tags(ListSamples("sintel", root)),
            (std::vector<std::array<int, 3>>{{1, 2, 1}, {2, 3, 2}, {51, 52, 1}, {52, 53, 2}}));
  EXPECT_EQ(Tags(ListSamples("sintel-final", root + "/training")), (std::vector<std::array<int, 3>>{{51, 52, 1}, {52, 53, 2}}));
  EXPECT_EQ(ListSamples("sintel-clean", root).size(), 2u);
  // A missing flow is an error naming it.
  std::filesystem::remove(root + "/training/flow/alley_1/frame_0002.flo");
  try {
    ListSamples("sintel", root);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame_0002.flo"), std::string::npos);
  }
}

// A KITTI-style sparse GT: valid on a checkerboard of 3x3 cells, flow = (x / 4, -y / 8).
void SparseGt(int w, int h, cv::Mat2f* flow, cv::Mat1b* valid) {
  *flow = cv::Mat2f(h, w);
  *valid = cv::Mat1b(h, w);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      (*flow)(y, x) = cv::Vec2f(x / 4.f, -y / 8.f);
      (*valid)(y, x) = ((x / 3 + y / 3) % 2) == 0;
    }
}

TEST(Datasets, KittiIsSparseWithItsValidMask) {
  const std::string root = fa::testing::MakeTempDir("kitti");
  cv::Mat2f flow;
  cv::Mat1b valid;
  SparseGt(kW, kH, &flow, &valid);
  for (int i = 0; i < 2; ++i) {
    char id[8];
    std::snprintf(id, sizeof id, "%06d", i);
    WriteTaggedPng(root + "/training/image_2/" + id + "_10.png", 2 * i);
    WriteTaggedPng(root + "/training/image_2/" + id + "_11.png", 2 * i + 1);
    MakeDirs(root + "/training/flow_occ");
    WriteKittiFlow(root + "/training/flow_occ/" + std::string(id) + "_10.png", flow, valid);
  }
  const auto refs = ListSamples("kitti", root);
  ASSERT_EQ(refs.size(), 2u);
  EXPECT_TRUE(refs[0].sparse);
  const RawSample s = LoadRawSample(refs[1]);
  EXPECT_TRUE(s.sparse);
  EXPECT_EQ(TagOf(s.img1), 2);
  EXPECT_EQ(TagOf(s.img2), 3);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      ASSERT_EQ(s.valid(y, x), valid(y, x) ? 1.f : 0.f);
      if (valid(y, x)) ASSERT_NEAR(s.flow(y, x)[0], x / 4.f, 1.f / 64) << x << "," << y;
      else ASSERT_EQ(s.flow(y, x), cv::Vec2f(0, 0));
    }
}

TEST(Datasets, Hd1kSequencesDropTheLastFlow) {
  const std::string root = fa::testing::MakeTempDir("hd1k");
  cv::Mat2f flow;
  cv::Mat1b valid;
  SparseGt(kW, kH, &flow, &valid);
  const int frames[] = {3, 2};
  for (int seq = 0; seq < 2; ++seq)
    for (int i = 0; i < frames[seq]; ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "%06d_%04d.png", seq, i);
      WriteTaggedPng(root + "/hd1k_input/image_2/" + name, 10 * seq + i);
      MakeDirs(root + "/hd1k_flow_gt/flow_occ");
      WriteKittiFlow(root + "/hd1k_flow_gt/flow_occ/" + name, cv::Mat2f(flow + cv::Scalar(10 * seq + i, 0)), valid);
    }
  // RAFT HD1K: pairs (i, i+1) with flow i for i < #flows - 1 in each sequence.
  const auto refs = ListSamples("hd1k", root);
  std::vector<std::array<int, 3>> want = {{0, 1, 0}, {1, 2, 1}, {10, 11, 10}};
  ASSERT_EQ(refs.size(), want.size());
  for (size_t i = 0; i < refs.size(); ++i) {
    EXPECT_TRUE(refs[i].sparse);
    const RawSample s = LoadRawSample(refs[i]);
    EXPECT_EQ(TagOf(s.img1), want[i][0]);
    EXPECT_EQ(TagOf(s.img2), want[i][1]);
    EXPECT_NEAR(s.flow(0, 0)[0], want[i][2], 1e-3);  // (0, 0) is valid in SparseGt
  }
}

TEST(Datasets, SpringForwardBackwardAndSubsampling) {
  const std::string root = fa::testing::MakeTempDir("spring");
  const std::string scene = root + "/train/0001";
  for (int i = 1; i <= 3; ++i) WriteTaggedPng(scene + "/frame_left/frame_left_000" + std::to_string(i) + ".png", i);
  const auto refs = ListSamples("spring", root);
  // SEA-RAFT Spring: forward (1,2) FW_0001, (2,3) FW_0002; backward (3,2) BW_0003, (2,1) BW_0002.
  ASSERT_EQ(refs.size(), 4u);
  const std::vector<std::pair<std::string, std::string>> want = {
      {"frame_left_0001", "flow_FW_left_0001.flo5"}, {"frame_left_0002", "flow_FW_left_0002.flo5"},
      {"frame_left_0003", "flow_BW_left_0003.flo5"}, {"frame_left_0002", "flow_BW_left_0002.flo5"}};
  for (size_t i = 0; i < refs.size(); ++i) {
    EXPECT_EQ(std::filesystem::path(refs[i].img1.path).stem(), want[i].first);
    EXPECT_EQ(std::filesystem::path(refs[i].flow.path).filename(), want[i].second);
    EXPECT_EQ(refs[i].subsample, 2);
  }
  EXPECT_EQ(std::filesystem::path(refs[2].img2.path).stem(), "frame_left_0002");
  if (!HaveFlo5()) GTEST_SKIP() << "no HDF5 plugin: .flo5 loading not checked";
  // GT at 2x: u = x, v = y at full resolution; [::2, ::2] gives (2x, 2y).
  cv::Mat2f full(2 * kH, 2 * kW);
  for (int y = 0; y < full.rows; ++y)
    for (int x = 0; x < full.cols; ++x) full(y, x) = cv::Vec2f(static_cast<float>(x), static_cast<float>(y));
  WriteFlow(refs[0].flow.path, full);
  const RawSample s = LoadRawSample(refs[0]);
  ASSERT_EQ(s.flow.size(), cv::Size(kW, kH));
  EXPECT_EQ(s.flow(5, 7), cv::Vec2f(14, 10));
  EXPECT_EQ(TagOf(s.img1), 1);
  EXPECT_EQ(TagOf(s.img2), 2);
  // GT at the image size is refused (it must be twice as large).
  WriteFlow(refs[1].flow.path, ConstFlow(1, 1));
  EXPECT_THROW(LoadRawSample(refs[1]), Error);
}

// A generated dataset of 3 samples written by the library's SampleWriter, in `layout`.
// Sample i: img1 tag 10i, img2 tag 10i+1, flow (i + 0.25, -i), valid 0 in the left 4 columns.
std::string MakeGenerated(Layout layout, FlowFormat format = FlowFormat::kFlo) {
  const std::string dir = fa::testing::MakeTempDir("gen");
  WriterOptions wo;
  wo.layout = layout;
  wo.format = format;
  SampleWriter writer(dir, wo);
  std::string manifest;
  std::unique_ptr<TarWriter> tar;
  if (layout == Layout::kWebDataset) tar = std::make_unique<TarWriter>(dir + "/shard-000000.tar");
  for (int i = 0; i < 3; ++i) {
    Pair p;
    cv::cvtColor(TaggedRgb(10 * i), p.img1, cv::COLOR_RGB2BGR);
    cv::cvtColor(TaggedRgb(10 * i + 1), p.img2, cv::COLOR_RGB2BGR);
    p.flow = ConstFlow(i + 0.25f, -static_cast<float>(i));
    p.valid = cv::Mat1b(kH, kW, uchar(1));
    p.valid.colRange(0, 4).setTo(0);
    p.occ = cv::Mat1b(kH, kW, uchar(0));
    p.hole = cv::Mat1b(kH, kW, uchar(0));
    SampleInfo info;
    info.id = "img" + std::to_string(i) + "_000";
    EncodedSample e = writer.Encode(p, info);
    if (tar) {
      e.line["shard"] = "shard-000000.tar";
      for (const EncodedFile& f : e.files) tar->Add(f.rel_path, f.bytes);
    } else {
      writer.WriteFiles(e);
    }
    manifest += JsonLineText(e.line);
  }
  if (tar) tar->Finish();
  WriteFileBytes(dir + "/manifest.jsonl", manifest.data(), manifest.size());
  return dir;
}

class GeneratedLayouts : public ::testing::TestWithParam<Layout> {};

TEST_P(GeneratedLayouts, ReadsEverySampleWithItsValidMask) {
  const std::string dir = MakeGenerated(GetParam());
  const auto refs = ListSamples("fa", dir);
  ASSERT_EQ(refs.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    if (GetParam() == Layout::kWebDataset) {
      EXPECT_GE(refs[i].img1.offset, 0);  // read in place from the tar
      EXPECT_EQ(refs[i].img1.path, dir + "/shard-000000.tar");
    }
    EXPECT_FALSE(refs[i].valid.empty());
    const RawSample s = LoadRawSample(refs[i]);
    EXPECT_FALSE(s.sparse);
    EXPECT_EQ(TagOf(s.img1), 10 * i);
    EXPECT_EQ(TagOf(s.img2), 10 * i + 1);
    EXPECT_EQ(s.img1(7, 9), cv::Vec3b(static_cast<uchar>(10 * i), 9, 7));  // RGB
    EXPECT_EQ(s.flow(5, 10), cv::Vec2f(i + 0.25f, -static_cast<float>(i)));
    EXPECT_EQ(s.valid(5, 3), 0.f);  // valid.png honoured
    EXPECT_EQ(s.flow(5, 3), cv::Vec2f(0, 0));
    EXPECT_EQ(cv::countNonZero(s.valid), (kW - 4) * kH);
  }
}

INSTANTIATE_TEST_SUITE_P(Layouts, GeneratedLayouts, ::testing::Values(Layout::kSamples, Layout::kFlat, Layout::kWebDataset));

TEST(Datasets, GeneratedKittiFlowInATar) {
  const std::string dir = MakeGenerated(Layout::kWebDataset, FlowFormat::kKitti);
  const auto refs = ListSamples("generated", dir);
  const RawSample s = LoadRawSample(refs[2]);
  EXPECT_NEAR(s.flow(5, 10)[0], 2.25f, 1e-6);
  EXPECT_EQ(s.valid(5, 3), 0.f);
  EXPECT_EQ(refs[2].dataset, "generated");
}

TEST(Datasets, TruncatedFilesAreErrorsNamingThem) {
  for (Layout layout : {Layout::kSamples, Layout::kWebDataset}) {
    const std::string dir = MakeGenerated(layout);
    auto refs = ListSamples("fa", dir);
    if (layout == Layout::kSamples) {
      testing::Truncate(refs[1].img2.path, 60);
    } else {
      refs[1].img2.size = 60;  // the member's first bytes only
    }
    try {
      LoadRawSample(refs[1]);
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(refs[1].img2.Describe()), std::string::npos) << e.what();
    }
    EXPECT_NO_THROW(LoadRawSample(refs[2]));
  }
}

TEST(Datasets, DenseValidRuleAndImageConversions) {
  const std::string root = fa::testing::MakeTempDir("rules");
  cv::Mat2f flow = ConstFlow(1, 2);
  flow(0, 0) = cv::Vec2f(1e10f, 0);              // .flo unknown
  flow(0, 1) = cv::Vec2f(std::nanf(""), 0);      // NaN
  flow(0, 2) = cv::Vec2f(0, 1000.f);             // |v| >= 1000
  flow(0, 3) = cv::Vec2f(-999.f, 0);             // still valid
  flow(0, 4) = cv::Vec2f(INFINITY, 0);
  for (int i = 1; i <= 2; ++i) WriteTaggedPng(root + "/training/clean/s/frame_000" + std::to_string(i) + ".png", i);
  WriteFlow(root + "/training/flow/s/frame_0001.flo", flow);
  auto refs = ListSamples("sintel-clean", root);
  ASSERT_EQ(refs.size(), 1u);
  RawSample s = LoadRawSample(refs[0]);
  EXPECT_EQ(s.valid(0, 0), 0.f);
  EXPECT_EQ(s.valid(0, 1), 0.f);
  EXPECT_EQ(s.valid(0, 2), 0.f);
  EXPECT_EQ(s.valid(0, 3), 1.f);
  EXPECT_EQ(s.valid(0, 4), 0.f);
  for (int x = 0; x < 5; ++x)
    if (x != 3) {
      EXPECT_EQ(s.flow(0, x), cv::Vec2f(0, 0));
    }
  EXPECT_EQ(cv::countNonZero(s.valid), kW * kH - 4);
  // A grey 16-bit img1: tiled to RGB and reduced to 8 bits; an RGBA img2: alpha dropped.
  cv::Mat1w grey(kH, kW, uint16_t(257 * 77));
  WritePng(root + "/training/clean/s/frame_0001.png", grey);
  cv::Mat4b bgra(kH, kW, cv::Vec4b(30, 20, 10, 128));
  WritePng(root + "/training/clean/s/frame_0002.png", bgra);
  s = LoadRawSample(refs[0]);
  EXPECT_EQ(s.img1(3, 3), cv::Vec3b(77, 77, 77));
  EXPECT_EQ(s.img2(3, 3), cv::Vec3b(10, 20, 30));
  // Sizes are checked.
  WriteTaggedPng(root + "/training/clean/s/frame_0002.png", 2, kW + 2, kH);
  EXPECT_THROW(LoadRawSample(refs[0]), Error);
}

TEST(Datasets, EmptyOrMissingFoldersAreErrors) {
  const std::string root = fa::testing::MakeTempDir("empty");
  for (const char* kind : {"chairs", "things", "sintel", "kitti", "hd1k", "spring", "fa"}) {
    try {
      ListSamples(kind, root);
      ADD_FAILURE() << kind;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(root), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(ListSamples("kitti", root + "/nope"), Error);
}

TEST(TarIndex, MembersReadInPlaceMatchReadTar) {
  const std::string dir = fa::testing::MakeTempDir("tar");
  {
    TarWriter w(dir + "/a.tar");
    w.Add("x.img1.png", std::vector<unsigned char>(1000, 7));
    w.Add("x.json", {'{', '}'});
    w.Add("empty", {});
    w.Add("y.flow.flo", std::vector<unsigned char>(513, 9));
    w.Finish();
  }
  const auto index = IndexTar(dir + "/a.tar");
  const auto all = ReadTar(dir + "/a.tar");
  ASSERT_EQ(index.size(), all.size());
  for (const auto& [name, data] : all) {
    ASSERT_TRUE(index.count(name)) << name;
    const TarMember m = index.at(name);
    EXPECT_EQ(ReadFileRange(dir + "/a.tar", m.offset, m.size, 1 << 20, name), data) << name;
  }
  // A truncated tar and a non-tar are errors naming the file.
  const std::vector<unsigned char> whole = ReadFileBytes(dir + "/a.tar");
  for (size_t keep : {1200, 1700}) {  // inside a member's data; inside a header
    WriteFileBytes(dir + "/a.tar", std::vector<unsigned char>(whole.begin(), whole.begin() + keep));
    EXPECT_THROW(IndexTar(dir + "/a.tar"), Error) << keep;
  }
  WriteFileBytes(dir + "/b.tar", std::vector<unsigned char>(1024, 'x'));
  EXPECT_THROW(IndexTar(dir + "/b.tar"), Error);
}

}  // namespace
}  // namespace fa::train
