// Issue #13: reads are bounded (regular files only, size caps) and photo sizes are checked from
// the header before any pixel memory is allocated.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "flowanything/io/file.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

// The message of the fa::Error `f` throws ("" when it does not throw).
template <class F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string MakeFifo(const std::string& name) {
  const std::string p = testing::MakeTempDir("fifo") + "/" + name;
  EXPECT_EQ(::mkfifo(p.c_str(), 0600), 0);
  return p;
}

TEST(ReadFileBytes, RefusesDevicesAndFifosAtOnce) {
  const std::string fifo = MakeFifo("flow.flo");
  for (const std::string& p : {std::string("/dev/zero"), fifo, std::string("/dev/null")}) {
    const std::string e = ErrorOf([&] { ReadFileBytes(p); });
    EXPECT_NE(e.find(p), std::string::npos) << e;
    EXPECT_NE(e.find("expected a regular file"), std::string::npos) << e;
  }
  EXPECT_NE(ErrorOf([&] { ReadFileBytes(fifo); }).find("a FIFO"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ReadFileBytes("/dev/zero"); }).find("a character device"), std::string::npos);
  // Every reader built on it: flows, images, tars.
  for (const std::string& p : {std::string("/dev/zero"), fifo}) {
    EXPECT_NE(ErrorOf([&] { ReadFlo(p); }).find(p), std::string::npos);
    EXPECT_NE(ErrorOf([&] { ReadPfm(p); }).find(p), std::string::npos);
    EXPECT_NE(ErrorOf([&] { ReadNpyFlow(p); }).find(p), std::string::npos);
    EXPECT_NE(ErrorOf([&] { ReadTar(p); }).find(p), std::string::npos);
    EXPECT_NE(ErrorOf([&] { DecodeImageFile(p); }).find(p), std::string::npos);
  }
  // A link to a regular file is followed; a link to a device is refused.
  const std::string d = testing::MakeTempDir("links");
  WriteFileBytes(d + "/real", std::vector<unsigned char>{1, 2, 3});
  std::filesystem::create_symlink(d + "/real", d + "/to_real");
  std::filesystem::create_symlink("/dev/zero", d + "/to_zero");
  EXPECT_EQ(ReadFileBytes(d + "/to_real").size(), 3u);
  EXPECT_NE(ErrorOf([&] { ReadFileBytes(d + "/to_zero"); }).find("a character device"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadFileBytes(d); }).find("is a directory"), std::string::npos);
}

TEST(ReadFileBytes, SizeCapNamesFileAndLimit) {
  const std::string d = testing::MakeTempDir("cap");
  WriteFileBytes(d + "/small", std::vector<unsigned char>(200, 7));
  EXPECT_EQ(ReadFileBytes(d + "/small", 200).size(), 200u);
  const std::string e = ErrorOf([&] { ReadFileBytes(d + "/small", 100); });
  EXPECT_NE(e.find(d + "/small"), std::string::npos) << e;
  EXPECT_NE(e.find("limit is 100 bytes"), std::string::npos) << e;
  // The default cap (1 GiB), from the size alone: a sparse 2 GiB file is refused without reading.
  const std::string big = d + "/big.flo";
  { std::ofstream(big).put('x'); }
  ASSERT_EQ(::truncate(big.c_str(), off_t{2} << 30), 0);
  const std::string eb = ErrorOf([&] { ReadFlo(big); });
  EXPECT_NE(eb.find(big), std::string::npos) << eb;
  EXPECT_NE(eb.find("1 GiB"), std::string::npos) << eb;
  EXPECT_NE(ErrorOf([&] { DecodeImageFile(big); }).find("512 MiB"), std::string::npos);
}

TEST(WriteFileBytes, EmptyWithNullPointer) {
  const std::string p = testing::MakeTempDir("empty") + "/e";
  WriteFileBytes(p, nullptr, 0);  // UBSan: no fwrite(nullptr, 1, 0)
  EXPECT_TRUE(std::filesystem::exists(p));
  EXPECT_EQ(std::filesystem::file_size(p), 0u);
}

long PeakRssKb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

TEST(ImageSize, HugeHeadersRefusedBeforeDecoding) {
  const std::string d = testing::MakeTempDir("huge");
  WriteFileBytes(d + "/side.png", testing::PngClaimingSize(30000, 30000));  // 2.7 GB of pixels if decoded
  WriteFileBytes(d + "/mp.png", testing::PngClaimingSize(8000, 8000));     // 64 MP, 192 MB
  const long before = PeakRssKb();
  const std::string e1 = ErrorOf([&] { ReadPhoto(d + "/side.png", nullptr, nullptr, 40); });
  EXPECT_NE(e1.find(d + "/side.png"), std::string::npos) << e1;
  EXPECT_NE(e1.find("30000x30000"), std::string::npos) << e1;
  const std::string e2 = ErrorOf([&] { ReadPhoto(d + "/mp.png", nullptr, nullptr, 40); });
  EXPECT_NE(e2.find(d + "/mp.png"), std::string::npos) << e2;
  EXPECT_NE(e2.find("8000x8000 = 64.0 megapixels"), std::string::npos) << e2;
  EXPECT_NE(e2.find("max_megapixels 40"), std::string::npos) << e2;
  // Nothing near the pixels' size was allocated (ru_maxrss is in KiB).
  EXPECT_LT(PeakRssKb() - before, 32 * 1024);
}

}  // namespace
}  // namespace fa

namespace fa {
namespace {

// fa_fuzz's finding: a size field of "-1" wrapped pos + size past the bounds check.
TEST(ReadTar, HugeOrNegativeSizeIsAnError) {
  const std::string d = testing::MakeTempDir("tar-size");
  {
    TarWriter w(d + "/a.tar");
    w.Add("a_000.img1.png", std::vector<unsigned char>(700, 3));
    w.Finish();
  }
  const std::vector<unsigned char> good = ReadFileBytes(d + "/a.tar");
  for (const char* field : {"-1", "-1000", "77777777777", "1777777777777777777777"}) {
    std::vector<unsigned char> b = good;
    std::fill(b.begin() + 124, b.begin() + 136, 0);
    std::memcpy(b.data() + 124, field, std::min<size_t>(12, std::strlen(field)));
    // A right header checksum, so that it is the size field that is judged.
    std::memset(b.data() + 148, ' ', 8);
    unsigned sum = 0;
    for (int i = 0; i < 512; ++i) sum += b[i];
    std::snprintf(reinterpret_cast<char*>(b.data()) + 148, 8, "%06o", sum);
    WriteFileBytes(d + "/bad.tar", b);
    const std::string e = ErrorOf([&] { ReadTar(d + "/bad.tar"); });
    EXPECT_NE(e.find("bad.tar"), std::string::npos) << field << ": " << e;
    EXPECT_TRUE(e.find("runs past the end") != std::string::npos || e.find("bad member size") != std::string::npos) << field << ": " << e;
  }
}

}  // namespace
}  // namespace fa
