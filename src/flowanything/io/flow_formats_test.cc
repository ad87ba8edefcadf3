// The flow-format module: round trips for every format, hand-made .npy / PFM files as other tools
// write them, bad input, and random bytes through every reader.
#include "flowanything/io/flow_formats.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>

#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"
#include "flowanything/util/rng.h"

namespace fa {
namespace {

using testing::RandomFlow;

// Expects a fa::Error whose message is one line naming `path`.
void ExpectFileError(const std::string& path, const std::function<void()>& f) {
  try {
    f();
    ADD_FAILURE() << path << ": accepted";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << "error must name the file: " << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << "error must be one line: " << m;
  }
}

#ifdef FA_BUILT_WITH_HDF5
// The .flo5 codec lives in a plugin: a build with HDF5 must find it.
TEST(FlowFormats, Hdf5PluginIsFound) { EXPECT_TRUE(HaveFlo5()); }
#endif

TEST(FlowFormats, EveryFormatRoundTripsWithUnknownPixels) {
  const std::string dir = testing::MakeTempDir("formats");
  // Quarter-pixel values survive KITTI's 1/64 px quantisation exactly.
  cv::Mat2f f = RandomFlow(19, 11, 100, 1);
  for (auto& v : f) v = cv::Vec2f(std::round(v[0] * 4) / 4, std::round(v[1] * 4) / 4);
  cv::Mat1b valid(f.size(), uchar(1));
  valid(3, 4) = 0;
  valid(10, 18) = 0;
  std::vector<std::string> exts = {".flo", ".png", ".pfm", ".npy"};
  if (HaveFlo5()) exts.push_back(".flo5");
  for (const std::string& e : exts) {
    SCOPED_TRACE(e);
    const std::string path = dir + "/f" + e;
    WriteFlowFile(path, f, valid);
    const FlowField g = ReadFlowFile(path);
    ASSERT_EQ(g.flow.size(), f.size());
    EXPECT_EQ(cv::countNonZero(g.valid != valid), 0);
    for (int y = 0; y < f.rows; ++y)
      for (int x = 0; x < f.cols; ++x)
        if (valid(y, x)) {
          ASSERT_EQ(g.flow(y, x), f(y, x)) << x << "," << y;
        }
  }
  // Upper-case extensions work too.
  WriteFlowFile(dir + "/F.FLO", f);
  EXPECT_EQ(ReadFlowFile(dir + "/F.FLO").flow.size(), f.size());
}

TEST(FlowFormats, NpyHeaderIsWhatNumpyWrites) {
  cv::Mat2f f(2, 3);
  for (int i = 0; i < 6; ++i) f(i / 3, i % 3) = cv::Vec2f(static_cast<float>(i), static_cast<float>(-i));
  const std::vector<unsigned char> b = EncodeNpyFlow(f);
  ASSERT_EQ(std::memcmp(b.data(), "\x93NUMPY\x01\x00", 8), 0);
  const size_t header_len = b[8] | (b[9] << 8);
  EXPECT_EQ((10 + header_len) % 64, 0u) << "numpy aligns the data to 64 bytes";
  const std::string h(b.begin() + 10, b.begin() + 10 + header_len);
  EXPECT_EQ(h.rfind("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3, 2), }", 0), 0u) << h;
  EXPECT_EQ(h.back(), '\n');
  ASSERT_EQ(b.size(), 10 + header_len + 6 * 2 * 4);
  float v;
  std::memcpy(&v, b.data() + 10 + header_len + (1 * 3 + 2) * 8 + 4, 4);  // row 1, column 2, v
  EXPECT_EQ(v, -5.f);
}

// A .npy as numpy writes it for float64 in Fortran order, built by hand.
TEST(FlowFormats, NpyReadsFloat64AndFortranOrder) {
  const int h = 2, w = 3;
  std::string header = "{'descr': '<f8', 'fortran_order': True, 'shape': (2, 3, 2), }";
  header.append(64 - (10 + header.size() + 1) % 64, ' ');
  header.push_back('\n');
  std::vector<unsigned char> b = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0, static_cast<unsigned char>(header.size()), 0};
  b.reserve(1024);
  b.insert(b.end(), header.begin(), header.end());
  // Fortran order: element (y, x, c) at y + h * (x + w * c); value 100 c + 10 y + x.
  std::vector<double> data(h * w * 2);
  for (int c = 0; c < 2; ++c)
    for (int x = 0; x < w; ++x)
      for (int y = 0; y < h; ++y) data[y + h * (x + w * c)] = 100 * c + 10 * y + x;
  const auto* p = reinterpret_cast<const unsigned char*>(data.data());
  b.insert(b.end(), p, p + data.size() * 8);
  const cv::Mat2f f = DecodeNpyFlow(b, "hand.npy");
  ASSERT_EQ(f.size(), cv::Size(w, h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      EXPECT_EQ(f(y, x)[0], 10 * y + x);
      EXPECT_EQ(f(y, x)[1], 100 + 10 * y + x);
    }
}

// FlyingThings stores flow as a 3-channel PFM (u, v, 0): the third channel is dropped.
TEST(FlowFormats, PfmFlowDropsTheThirdChannelAndRefusesOneChannel) {
  const std::string dir = testing::MakeTempDir("pfmflow");
  cv::Mat3f bgr(4, 5);  // ReadPfm / WritePfm hold BGR in memory, RGB = (u, v, w) on disk
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 5; ++x) bgr(y, x) = cv::Vec3f(7.f, -1.f * y, 0.5f * x);
  WritePfm(dir + "/ft.pfm", bgr);
  const FlowField f = ReadFlowFile(dir + "/ft.pfm");
  EXPECT_EQ(f.flow(3, 4), cv::Vec2f(2.f, -3.f));
  EXPECT_EQ(cv::countNonZero(f.valid), 20);
  // On disk the first row is the bottom one and the first value is u.
  const auto bytes = ReadFileBytes(dir + "/ft.pfm");
  float first[3];
  std::memcpy(first, bytes.data() + (bytes.size() - 4 * 5 * 12), 12);  // data: 4 rows of 5 x 3 floats
  EXPECT_EQ(first[0], 0.f);   // bottom row (y = 3) first: x = 0 -> u = 0
  EXPECT_EQ(first[1], -3.f);  // v = -y
  EXPECT_EQ(first[2], 7.f);
  WritePfm(dir + "/depth.pfm", cv::Mat1f(4, 5, 1.f));
  ExpectFileError(dir + "/depth.pfm", [&] { ReadFlowFile(dir + "/depth.pfm"); });
}

TEST(FlowFormats, BadInputIsOneLineNamingTheFile) {
  const std::string dir = testing::MakeTempDir("formats-bad");
  const cv::Mat2f f = RandomFlow(8, 6, 5, 2);
  WriteFlowFile(dir + "/ok.flo", f);
  const auto flo = ReadFileBytes(dir + "/ok.flo");
  WriteFileBytes(dir + "/trunc.flo", flo.data(), flo.size() - 3);
  ExpectFileError(dir + "/trunc.flo", [&] { ReadFlowFile(dir + "/trunc.flo"); });
  auto tag = flo;
  tag[3] = 'X';
  WriteFileBytes(dir + "/tag.flo", tag);
  ExpectFileError(dir + "/tag.flo", [&] { ReadFlowFile(dir + "/tag.flo"); });
  auto absurd = flo;
  const int32_t big = 1 << 30;
  std::memcpy(absurd.data() + 8, &big, 4);
  WriteFileBytes(dir + "/absurd.flo", absurd);
  ExpectFileError(dir + "/absurd.flo", [&] { ReadFlowFile(dir + "/absurd.flo"); });
  ExpectFileError(dir + "/missing.npy", [&] { ReadFlowFile(dir + "/missing.npy"); });
  ExpectFileError(dir + "/x.txt", [&] { ReadFlowFile(dir + "/x.txt"); });

  WriteFlowFile(dir + "/ok.npy", f);
  auto npy = ReadFileBytes(dir + "/ok.npy");
  WriteFileBytes(dir + "/trunc.npy", npy.data(), npy.size() - 1);
  ExpectFileError(dir + "/trunc.npy", [&] { ReadFlowFile(dir + "/trunc.npy"); });
  std::string s(npy.begin(), npy.end());
  s.replace(s.find("(6, 8, 2)"), 9, "(6, 8, 3)");
  WriteFileBytes(dir + "/shape.npy", s.data(), s.size());
  ExpectFileError(dir + "/shape.npy", [&] { ReadFlowFile(dir + "/shape.npy"); });
  s.replace(s.find("(6, 8, 3)"), 9, "(9999999999999, 8, 2)");
  WriteFileBytes(dir + "/huge.npy", s.data(), s.size());
  ExpectFileError(dir + "/huge.npy", [&] { ReadFlowFile(dir + "/huge.npy"); });
  std::string i4(npy.begin(), npy.end());
  i4.replace(i4.find("<f4"), 3, "<i4");
  WriteFileBytes(dir + "/int.npy", i4.data(), i4.size());
  ExpectFileError(dir + "/int.npy", [&] { ReadFlowFile(dir + "/int.npy"); });

  WriteFileBytes(dir + "/text.flo5", "not hdf5", 8);
  ExpectFileError(dir + "/text.flo5", [&] { ReadFlowFile(dir + "/text.flo5"); });
  if (HaveFlo5()) {
    WriteFlowFile(dir + "/ok.flo5", f);
    const auto h5 = ReadFileBytes(dir + "/ok.flo5");
    WriteFileBytes(dir + "/trunc.flo5", h5.data(), h5.size() / 2);
    ExpectFileError(dir + "/trunc.flo5", [&] { ReadFlowFile(dir + "/trunc.flo5"); });
  }
}

// The bytes decoders (for tar members): the writers' bytes come back, and bad bytes are one-line
// errors naming `what`.
TEST(FlowFormats, BytesDecodersRoundTripAndNameWhat) {
  cv::Mat2f f = RandomFlow(9, 5, 40, 6);
  cv::Mat1b valid(f.size(), uchar(1));
  valid(2, 3) = 0;
  const cv::Mat2f flo = DecodeFlo(EncodeFlo(f, valid), "a.tar:x.flo");
  ASSERT_EQ(flo.size(), f.size());
  const cv::Mat1b known = KnownFlowMask(flo);
  EXPECT_EQ(known(2, 3), 0);
  EXPECT_EQ(cv::countNonZero(known), static_cast<int>(f.total()) - 1);
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x)
      if (valid(y, x)) {
        ASSERT_EQ(std::memcmp(&f(y, x), &flo(y, x), 8), 0);
      }

  cv::Mat2f q(f.size());  // KITTI holds 1/64 px steps
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) q(y, x) = cv::Vec2f(std::round(f(y, x)[0] * 64) / 64, std::round(f(y, x)[1] * 64) / 64);
  const FlowField kitti = DecodeKittiFlow(EncodeKittiFlow(q, valid), "a.tar:x.png");
  ASSERT_EQ(kitti.flow.size(), q.size());
  EXPECT_EQ(cv::norm(kitti.valid != valid, cv::NORM_INF), 0);
  for (int y = 0; y < q.rows; ++y)
    for (int x = 0; x < q.cols; ++x)
      if (valid(y, x)) {
        ASSERT_EQ(kitti.flow(y, x), q(y, x)) << y << "," << x;
      }

  // The same bytes through the path readers give the same fields.
  const std::string dir = testing::MakeTempDir("formats-bytes");
  WriteFlo(dir + "/a.flo", f, valid);
  EXPECT_EQ(std::memcmp(ReadFlo(dir + "/a.flo").data, flo.data, f.total() * 8), 0);
  WriteKittiFlow(dir + "/a.png", q, valid);
  const FlowField from_file = ReadFlowFile(dir + "/a.png");
  EXPECT_EQ(cv::norm(from_file.flow, kitti.flow, cv::NORM_INF), 0);

  // Truncated, wrong tag, not a KITTI PNG: fa::Error naming `what`.
  const std::vector<unsigned char> flo_bytes = EncodeFlo(f);
  const std::vector<unsigned char> png_bytes = EncodeKittiFlow(q, valid);
  const std::string what = "shard-000.tar:000007.flow.flo";
  for (const size_t keep : {size_t(0), size_t(5), size_t(12), flo_bytes.size() - 1}) {
    const std::vector<unsigned char> cut(flo_bytes.begin(), flo_bytes.begin() + keep);
    ExpectFileError(what, [&] { DecodeFlo(cut, what); });
  }
  try {
    DecodeFlo(std::vector<unsigned char>(flo_bytes.begin(), flo_bytes.end() - 8), what);
    FAIL() << "truncated .flo decoded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated .flo"), std::string::npos) << e.what();
  }
  std::vector<unsigned char> tag = flo_bytes;
  tag[0] = 'X';
  ExpectFileError(what, [&] { DecodeFlo(tag, what); });
  for (const size_t keep : {size_t(0), size_t(8), png_bytes.size() / 2, png_bytes.size() - 1}) {
    const std::vector<unsigned char> cut(png_bytes.begin(), png_bytes.begin() + keep);
    ExpectFileError(what, [&] { DecodeKittiFlow(cut, what); });
  }
  ExpectFileError(what, [&] { DecodeKittiFlow(EncodePng(cv::Mat3b(4, 4, cv::Vec3b(1, 2, 3))), what); });
}

// Random bytes, and valid files cut short or with bytes flipped, through every reader: each
// either reads or throws fa::Error; nothing else escapes and nothing crashes.
TEST(FlowFormats, RandomBytesNeverCrashAReader) {
  const std::string dir = testing::MakeTempDir("formats-fuzz");
  const cv::Mat2f f = RandomFlow(7, 5, 20, 3);
  std::vector<std::string> exts = {".flo", ".png", ".pfm", ".npy"};
  if (HaveFlo5()) exts.push_back(".flo5");
  Rng rng(11);
  int errors = 0, reads = 0;
  for (const std::string& e : exts) {
    WriteFlowFile(dir + "/seed" + e, f);
    const auto good = ReadFileBytes(dir + "/seed" + e);
    const int rounds = e == ".flo5" ? 90 : 150;
    for (int i = 0; i < rounds; ++i) {
      std::vector<unsigned char> b;
      switch (i % 3) {
        case 0:  // pure noise, sometimes behind the right magic
          b.resize(rng.NextU64() % 300);
          for (auto& c : b) c = static_cast<unsigned char>(rng.NextU64());
          if (b.size() > 8 && i % 2) std::memcpy(b.data(), good.data(), 8);
          break;
        case 1:  // truncated
          b.assign(good.begin(), good.begin() + rng.NextU64() % good.size());
          break;
        default:  // a few bits flipped, in the header or anywhere (HDF5 metadata lies all over)
          b = good;
          for (int k = 0; k < 4; ++k) {
            const size_t range = i % 2 ? b.size() : std::min<size_t>(b.size(), 128);
            b[rng.NextU64() % range] ^= 1 << (rng.NextU64() % 8);
          }
      }
      const std::string path = dir + "/fuzz" + e;
      WriteFileBytes(path, b);
      try {
        const FlowField r = ReadFlowFile(path);
        EXPECT_EQ(r.valid.size(), r.flow.size());
        ++reads;
      } catch (const Error& err) {
        ++errors;
        EXPECT_NE(std::string(err.what()).find(path), std::string::npos) << err.what();
      }
    }
  }
  EXPECT_GT(errors, 100);
}

}  // namespace
}  // namespace fa
