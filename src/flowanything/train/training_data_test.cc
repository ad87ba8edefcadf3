// The training stream: the weighted mix, the per-epoch permutation, skipped samples, and a batch
// loader whose batches do not depend on workers, prefetch, the start step or the rank split.
#include "flowanything/train/training_data.h"

#include <map>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/sample_writer.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/train/train_test_helpers.h"
#include "flowanything/util/error.h"

namespace fa::train {
namespace {

constexpr int kW = 96, kH = 64;

// A generated dataset (samples layout) of `n` textured pairs.
std::string MakeGenerated(int n) {
  const std::string dir = fa::testing::MakeTempDir("td-gen");
  SampleWriter writer(dir, WriterOptions{});
  std::string manifest;
  for (int i = 0; i < n; ++i) {
    Pair p;
    cv::Mat2f flow;
    testing::SyntheticPair(kW, kH, 100 + i, &p.img1, &p.img2, &flow);
    p.flow = flow;
    p.valid = cv::Mat1b(kH, kW, uchar(1));
    p.occ = cv::Mat1b(kH, kW, uchar(0));
    p.hole = cv::Mat1b(kH, kW, uchar(0));
    SampleInfo info;
    info.id = std::string("s").append(std::to_string(i)).append("_000");
    manifest += JsonLineText(writer.Write(p, info));
  }
  WriteFileBytes(dir + "/manifest.jsonl", manifest.data(), manifest.size());
  return dir;
}

// A KITTI folder of `n` pairs.
std::string MakeKitti(int n) {
  const std::string root = fa::testing::MakeTempDir("td-kitti");
  testing::MakeDirs(root + "/training/image_2");
  testing::MakeDirs(root + "/training/flow_occ");
  for (int i = 0; i < n; ++i) {
    char id[8];
    std::snprintf(id, sizeof id, "%06d", i);
    WritePng(root + "/training/image_2/" + id + "_10.png", testing::Texture(kW + 8, kH, 200 + i));
    WritePng(root + "/training/image_2/" + id + "_11.png", testing::Texture(kW + 8, kH, 300 + i));
    cv::Mat1b valid(kH, kW + 8, uchar(0));
    valid.rowRange(kH / 2, kH).setTo(1);
    WriteKittiFlow(root + "/training/flow_occ/" + id + "_10.png", cv::Mat2f(kH, kW + 8, cv::Vec2f(1.5f, -0.5f)), valid);
  }
  return root;
}

struct Fixture {
  std::string gen = MakeGenerated(5), kitti = MakeKitti(3);
  TrainingDataOptions Options(uint64_t seed = 1234) const {
    TrainingDataOptions o;
    o.spec = "fa:" + gen + "*2+kitti:" + kitti;
    o.crop_h = 48, o.crop_w = 64;
    o.seed = seed;
    return o;
  }
};
const Fixture& Data() {
  static const Fixture* f = new Fixture;
  return *f;
}

bool Same(const TrainSample& a, const TrainSample& b) {
  return cv::norm(a.img1, b.img1, cv::NORM_INF) == 0 && cv::norm(a.img2, b.img2, cv::NORM_INF) == 0 &&
         cv::norm(a.flow, b.flow, cv::NORM_INF) == 0 && cv::norm(a.valid, b.valid, cv::NORM_INF) == 0;
}
bool Same(const Batch& a, const Batch& b) {
  if (a.step != b.step || a.samples.size() != b.samples.size()) return false;
  for (size_t i = 0; i < a.samples.size(); ++i)
    if (!Same(a.samples[i], b.samples[i])) return false;
  return true;
}

TEST(TrainingData, WeightedMixAndPerEpochPermutation) {
  const TrainingData d(Data().Options());
  ASSERT_EQ(d.size(), 2 * 5 + 3);
  EXPECT_EQ(d.Describe(), "fa:" + Data().gen + " x2 (5 samples) + kitti:" + Data().kitti + " (3)");
  for (int64_t epoch = 0; epoch < 3; ++epoch) {
    std::map<std::string, int> count;
    for (int64_t k = epoch * d.size(); k < (epoch + 1) * d.size(); ++k) ++count[d.RefFor(k).name];
    ASSERT_EQ(count.size(), 8u);
    for (const auto& [name, n] : count) EXPECT_EQ(n, name.starts_with("fa/") ? 2 : 1) << name;
  }
  // Epochs are shuffled differently, and the seed changes the order.
  std::vector<std::string> e0, e1, other;
  const TrainingData d2(Data().Options(99));
  for (int64_t k = 0; k < d.size(); ++k) {
    e0.push_back(d.RefFor(k).name);
    e1.push_back(d.RefFor(k + d.size()).name);
    other.push_back(d2.RefFor(k).name);
  }
  EXPECT_NE(e0, e1);
  EXPECT_NE(e0, other);
  // KITTI alone is the fine-tuning stage: no flip, -0.2..0.4.
  TrainingDataOptions ko = Data().Options();
  ko.spec = "kitti:" + Data().kitti;
  const TrainingData k(ko);
  EXPECT_FALSE(k.AugmentFor(0).do_flip);
  EXPECT_DOUBLE_EQ(k.AugmentFor(0).min_scale, -0.2);
  EXPECT_TRUE(d.AugmentFor(1).do_flip);
}

TEST(TrainingData, SameSeedSameSamples) {
  const TrainingData a(Data().Options()), b(Data().Options());
  for (int64_t k = 0; k < 8; ++k) {
    const TrainSample x = a.Load(k, nullptr), y = b.Load(k, nullptr);
    EXPECT_TRUE(Same(x, y)) << k;
    EXPECT_EQ(x.img1.size(), cv::Size(64, 48));
  }
  EXPECT_FALSE(Same(a.Load(0, nullptr), a.Load(1, nullptr)));
}

TEST(BatchLoader, BatchesIndependentOfWorkersPrefetchStartAndRanks) {
  const TrainingData d(Data().Options());
  const int batch = 4;
  std::vector<Batch> ref;
  {
    BatchLoader l(d, 0, batch, 0, batch, 1, 1);
    for (int s = 0; s < 5; ++s) ref.push_back(l.Next());
  }
  for (int s = 0; s < 5; ++s) {
    EXPECT_EQ(ref[s].step, s);
    ASSERT_EQ(ref[s].samples.size(), 4u);
    EXPECT_TRUE(Same(ref[s].samples[1], d.Load(s * batch + 1, nullptr)));
  }
  {
    BatchLoader l(d, 0, batch, 0, batch, 3, 4);
    for (int s = 0; s < 5; ++s) EXPECT_TRUE(Same(l.Next(), ref[s])) << s;
  }
  {
    BatchLoader l(d, 3, batch, 0, batch, 2, 2);  // resumed at step 3
    EXPECT_TRUE(Same(l.Next(), ref[3]));
    EXPECT_TRUE(Same(l.Next(), ref[4]));
  }
  {
    BatchLoader r0(d, 0, batch, 0, 2, 2, 2), r1(d, 0, batch, 2, 2, 1, 3);  // two ranks
    for (int s = 0; s < 5; ++s) {
      Batch a = r0.Next(), b = r1.Next();
      ASSERT_EQ(a.samples.size(), 2u);
      Batch joined;
      joined.step = a.step;
      joined.samples = a.samples;
      joined.samples.insert(joined.samples.end(), b.samples.begin(), b.samples.end());
      EXPECT_TRUE(Same(joined, ref[s])) << s;
    }
  }
}

TEST(BatchLoader, StopsCleanlyWithoutNext) {
  const TrainingData d(Data().Options());
  for (int i = 0; i < 3; ++i) BatchLoader l(d, 0, 4, 0, 4, 3, 2);
  EXPECT_THROW(BatchLoader(d, 0, 4, 2, 3, 1, 1), Error);  // slots past the batch
}

TEST(TrainingData, CorruptSamplesAreSkippedAndCounted) {
  const std::string gen = MakeGenerated(4);
  testing::Truncate(gen + "/s2_000/img2.png", 100);
  TrainingDataOptions o;
  o.spec = gen + "*2";
  o.crop_h = 48, o.crop_w = 64;
  const TrainingData d(o);
  int skipped = 0;
  for (int64_t k = 0; k < d.size(); ++k) {
    std::vector<std::string> sk;
    const TrainSample t = d.Load(k, &sk);
    EXPECT_EQ(t.img1.size(), cv::Size(64, 48));
    EXPECT_EQ(sk.size(), d.RefFor(k).name == "fa/s2_000" ? 1u : 0u);
    for (const std::string& m : sk) {
      EXPECT_NE(m.find("fa/s2_000"), std::string::npos) << m;
      EXPECT_NE(m.find("img2.png"), std::string::npos) << m;
    }
    skipped += static_cast<int>(sk.size());
    // The replacement is deterministic.
    if (!sk.empty()) {
      EXPECT_TRUE(Same(t, d.Load(k, nullptr)));
    }
  }
  EXPECT_EQ(skipped, 2);  // the sample is twice in the mix
  // Through the loader: the batches still come, with the failures listed.
  BatchLoader l(d, 0, 4, 0, 4, 2, 2);
  int listed = 0;
  for (int s = 0; s < 2; ++s) listed += static_cast<int>(l.Next().skipped.size());
  EXPECT_EQ(listed, 2);
}

TEST(TrainingData, AllSamplesBrokenIsAnErrorFromNext) {
  const std::string gen = MakeGenerated(1);
  TrainingDataOptions o;
  o.spec = gen;
  o.crop_h = 48, o.crop_w = 64;
  const TrainingData d(o);
  testing::Truncate(gen + "/s0_000/img1.png", 50);
  std::vector<std::string> sk;
  EXPECT_THROW(d.Load(0, &sk), Error);
  EXPECT_EQ(sk.size(), 100u);
  BatchLoader l(d, 0, 2, 0, 2, 2, 2);
  EXPECT_THROW(l.Next(), Error);
}

TEST(TrainingData, OptionErrors) {
  TrainingDataOptions o;
  EXPECT_THROW(o.Check(), OptionError);  // empty spec
  o.spec = "nope:/x";
  EXPECT_THROW(o.Check(), OptionError);
  o.spec = "/definitely/missing";
  EXPECT_NO_THROW(o.Check());  // Check touches no file
  EXPECT_THROW(TrainingData{o}, Error);
}

}  // namespace
}  // namespace fa::train
