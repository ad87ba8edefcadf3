// python/flowanything_data (the pure-Python reader of generated datasets) against the C++ reader
// the trainer uses (ListSamples + LoadRawSample), on datasets made by `flowanything generate` in
// every layout: the same images, flows and valid masks, bit for bit. Run with /usr/bin/python3
// (Debian's numpy and Pillow); skipped when they are missing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>
#include <cstring>
#include <fstream>
#include <iterator>

#include "flowanything/testing/test_data.h"
#include "flowanything/train/flow_datasets.h"

namespace fa::train {
namespace {

std::vector<char> ReadAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// Writes, for each sample, ID.img1 / .img2 (HxWx3 uint8 RGB), ID.flow (HxWx2 float32) and ID.valid
// (HxW uint8: valid.png, the KITTI B channel, |u|, |v| < 1000 and finite, as the trainer's rule).
constexpr const char* kDump = R"(
import sys, numpy as np, flowanything_data as F
ds = F.open_dataset(sys.argv[1])
for i in range(len(ds)):
    s = ds.read(i)
    f = s["flow"]
    v = (s["valid"] if s["valid"] is not None else np.ones(f.shape[:2], bool))
    v = v & (np.abs(f[..., 0]) < 1000) & (np.abs(f[..., 1]) < 1000) & np.isfinite(f).all(-1)
    base = sys.argv[2] + "/" + s["id"]
    s["img1"].tofile(base + ".img1"); s["img2"].tofile(base + ".img2")
    f.astype("<f4").tofile(base + ".flow"); v.astype(np.uint8).tofile(base + ".valid")
print(len(ds))
)";

TEST(PythonReader, SameArraysAsTheCppReaderInEveryLayout) {
  if (std::system("/usr/bin/python3 -c 'import numpy, PIL' > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 with numpy and Pillow is missing: the Python reader is not tested";
  const std::string tmp = testing::MakeTempDir("python-reader");
  { std::ofstream(tmp + "/dump.py") << kDump; }
  for (const std::string flags : {"--layout samples --format flo --objects 2", "--layout flat --format kitti",
                                  "--layout webdataset --format flo --objects 1"}) {
    SCOPED_TRACE(flags);
    const std::string d = testing::MakeTempDir("python-reader-ds") + "/ds";
    ASSERT_EQ(testing::RunCliBinary("generate --out " + d + " --pairs-per-image 2 --seed 4 -q " + flags), 0);
    const std::string out = testing::MakeTempDir("python-reader-out");
    const std::string cmd = "PYTHONDONTWRITEBYTECODE=1 PYTHONPATH=" + std::string(FA_SOURCE_DIR) + "/python /usr/bin/python3 " + tmp + "/dump.py " + d +
                            " " + out + " > " + out + "/count.txt";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    const std::vector<SampleRef> refs = ListSamples("fa", d);
    ASSERT_EQ(refs.size(), 2u);
    for (const SampleRef& ref : refs) {
      const std::string id = ref.name.substr(ref.name.find('/') + 1);  // "fa/ID"
      const RawSample r = LoadRawSample(ref);
      const std::string base = out + "/" + id;
      const std::vector<char> img1 = ReadAll(base + ".img1"), img2 = ReadAll(base + ".img2");
      const std::vector<char> flow = ReadAll(base + ".flow"), valid = ReadAll(base + ".valid");
      ASSERT_TRUE(r.img1.isContinuous() && r.img2.isContinuous() && r.flow.isContinuous());
      ASSERT_EQ(img1.size(), r.img1.total() * 3) << id;
      EXPECT_EQ(std::memcmp(img1.data(), r.img1.data, img1.size()), 0) << id << ": img1";
      ASSERT_EQ(img2.size(), r.img2.total() * 3) << id;
      EXPECT_EQ(std::memcmp(img2.data(), r.img2.data, img2.size()), 0) << id << ": img2";
      ASSERT_EQ(flow.size(), r.flow.total() * 8) << id;
      EXPECT_EQ(std::memcmp(flow.data(), r.flow.data, flow.size()), 0) << id << ": flow";
      ASSERT_EQ(valid.size(), r.valid.total()) << id;
      long differ = 0, invalid = 0;
      for (int y = 0; y < r.valid.rows; ++y)
        for (int x = 0; x < r.valid.cols; ++x) {
          const bool c = r.valid(y, x) > 0.5f, p = valid[static_cast<size_t>(y) * r.valid.cols + x] != 0;
          differ += c != p;
          invalid += !c;
        }
      EXPECT_EQ(differ, 0) << id << ": valid (" << invalid << " invalid pixels in C++)";
    }
  }
}

// The official RAFT code (../shared/ref/RAFT, never in this repository) trains on a generated
// dataset through flowanything_data.torch: python/examples/train_official_raft.py, 2 steps.
TEST(PythonReader, TheOfficialRaftTrainsOnAGeneratedDatasetThroughIt) {
  FA_REQUIRE_SHARED_DATA(data);
  const std::string raft = data + "/../ref/RAFT";
  if (std::system(("test -f " + raft + "/core/raft.py").c_str()) != 0) GTEST_SKIP() << raft << " is absent";
  if (std::system("/usr/bin/python3 -c 'import numpy, PIL, torch' > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 with numpy, Pillow and torch is missing";
  const std::string d = testing::MakeTempDir("python-raft") + "/ds";
  ASSERT_EQ(testing::RunCliBinary("generate --out " + d + " --pairs-per-image 4 --seed 2 -q"), 0);
  const std::string log = d + "/../log.txt";
  const std::string src(FA_SOURCE_DIR);
  const std::string cmd = "OMP_NUM_THREADS=2 PYTHONDONTWRITEBYTECODE=1 PYTHONPATH=" + src + "/python /usr/bin/python3 " + src +
                          "/python/examples/train_official_raft.py --raft " + raft + " --data " + d +
                          " --steps 2 --small --crop 128 160 > " + log + " 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream f(log);
  std::string line;
  std::vector<double> losses;
  while (std::getline(f, line))
    if (line.rfind("step ", 0) == 0) losses.push_back(std::stod(line.substr(line.find("loss ") + 5)));
  ASSERT_EQ(losses.size(), 2u);
  for (double l : losses) EXPECT_TRUE(std::isfinite(l) && l > 0) << l;
}

}  // namespace
}  // namespace fa::train
