// The PNG/JPEG codecs (our deflate, libdeflate/libspng, libjpeg-turbo) against OpenCV's
// imgcodecs, which they replace: decoded pixels must be identical for every kind of file the
// program reads.
#include "flowanything/io/image_codec.h"

#include <gtest/gtest.h>
#include <cstring>
#include <zlib.h>

#include <opencv2/imgcodecs.hpp>

#include "flowanything/io/file.h"
#include "flowanything/io/image_io.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

void ExpectSame(const cv::Mat& a, const cv::Mat& b, const std::string& what) {
  ASSERT_EQ(a.type(), b.type()) << what;
  ASSERT_EQ(a.size(), b.size()) << what;
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0) << what;
}

cv::Mat Random(int rows, int cols, int type, uint64_t seed) {
  cv::Mat m(rows, cols, type);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, CV_MAT_DEPTH(type) == CV_16U ? 65536 : 256);
  return m;
}

// Every PNG layout we write or users give: grey, BGR, BGRA, 8 and 16 bits, as OpenCV writes them.
TEST(ImageCodec, PngDecodesAsOpenCv) {
  for (int type : {CV_8UC1, CV_8UC3, CV_8UC4, CV_16UC1, CV_16UC3, CV_16UC4}) {
    const cv::Mat m = Random(37, 53, type, type);
    std::vector<unsigned char> cv_png;
    ASSERT_TRUE(cv::imencode(".png", m, cv_png));
    ExpectSame(DecodeImage(cv_png, "cv.png"), m, "OpenCV-written type " + std::to_string(type));
    // Ours decodes back to the same pixels, and OpenCV reads ours the same.
    const std::vector<unsigned char> ours = EncodePngBytes(m);
    ExpectSame(DecodeImage(ours, "ours.png"), m, "round trip type " + std::to_string(type));
    const std::vector<unsigned char> as_mask = EncodePngBytes(m, PngContent::kMask);
    ExpectSame(DecodeImage(as_mask, "mask.png"), m, "mask setting, type " + std::to_string(type));
    ExpectSame(cv::imdecode(as_mask, cv::IMREAD_UNCHANGED), m, "OpenCV reading a mask PNG, type " + std::to_string(type));
    ExpectSame(cv::imdecode(ours, cv::IMREAD_UNCHANGED), m, "OpenCV reading ours, type " + std::to_string(type));
    ImageHeader h;
    ASSERT_TRUE(PeekImageHeader(ours.data(), ours.size(), &h));
    EXPECT_EQ(h.width, 53);
    EXPECT_EQ(h.height, 37);
    EXPECT_EQ(h.channels, m.channels());
    EXPECT_EQ(h.depth, m.depth());
  }
}

// The real photos (RGB PNG, grey PNG, JPEG) decode exactly as cv::imread(IMREAD_UNCHANGED).
TEST(ImageCodec, SharedPhotosDecodeAsOpenCv) {
  FA_REQUIRE_SHARED_DATA(data);
  int n = 0;
  for (const char* name : {"astronaut.png", "camera.png", "coffee.png", "chelsea.png", "grace_hopper.jpg", "rocket.jpg",
                           "china.jpg", "flower.jpg"}) {
    const std::string path = data + "/photos/" + name;
    ExpectSame(DecodeImage(ReadFileBytes(path), path), cv::imread(path, cv::IMREAD_UNCHANGED), path);
    ++n;
  }
  EXPECT_EQ(n, 8);
}

TEST(ImageCodec, JpegRoundTripAndGrey) {
  const cv::Mat grey = Random(40, 48, CV_8UC1, 3);
  const std::vector<unsigned char> jpg = EncodeJpegBytes(grey, 90);
  ExpectSame(DecodeImage(jpg, "g.jpg"), cv::imdecode(jpg, cv::IMREAD_UNCHANGED), "grey JPEG");
  cv::Mat3b smooth(64, 64);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) smooth(y, x) = cv::Vec3b(4 * x, 4 * y, 128);
  const cv::Mat back = DecodeImage(EncodeJpegBytes(smooth, 95), "s.jpg");
  ASSERT_EQ(back.type(), CV_8UC3);
  EXPECT_LT(cv::norm(back, smooth, cv::NORM_L1) / smooth.total() / 3, 3.0);  // lossy, but close
}

// Formats other than PNG/JPEG go through the OpenCV codecs plugin.
TEST(ImageCodec, OtherFormatsThroughThePlugin) {
  const cv::Mat m = Random(20, 30, CV_16UC1, 9);
  std::vector<unsigned char> tif;
  ASSERT_TRUE(cv::imencode(".tiff", m, tif));
  ExpectSame(DecodeImage(tif, "a.tiff"), m, "TIFF via plugin");
  ExpectSame(DecodeImage(EncodeWithPlugin(m, ".tiff"), "b.tiff"), m, "TIFF written via plugin");
  const std::vector<unsigned char> junk = {'n', 'o', 't', ' ', 'a', 'n', ' ', 'i', 'm', 'a', 'g', 'e'};
  try {
    DecodeImage(junk, "junk.bin");
    FAIL() << "junk decoded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("junk.bin"), std::string::npos) << e.what();
  }
}

// Binary PPM / PGM (io/pnm.h, no plugin) as OpenCV reads them: BGR, 8 and 16 bits.
TEST(ImageCodec, PnmDecodesAsOpenCv) {
  for (const int type : {CV_8UC3, CV_8UC1, CV_16UC3, CV_16UC1}) {
    const cv::Mat m = Random(7, 9, type, 4 + type);
    std::vector<unsigned char> pnm;
    ASSERT_TRUE(cv::imencode(CV_MAT_CN(type) == 3 ? ".ppm" : ".pgm", m, pnm, {cv::IMWRITE_PXM_BINARY, 1}));
    ExpectSame(DecodeImage(pnm, "a.ppm"), cv::imdecode(pnm, cv::IMREAD_UNCHANGED), "PNM type " + std::to_string(type));
    ExpectSame(DecodeImage(pnm, "a.ppm"), m, "PNM round trip, type " + std::to_string(type));
  }
  const std::string truncated = "P6\n9 7\n255\n" + std::string(20, 'x');
  try {
    DecodeImage(std::vector<unsigned char>(truncated.begin(), truncated.end()), "cut.ppm");
    FAIL() << "truncated PPM decoded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cut.ppm"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("truncated PPM"), std::string::npos) << e.what();
  }
}

// Corrupt PNG data and a header claiming an absurd size are errors naming the file, before any
// large allocation.
TEST(ImageCodec, CorruptAndHugeHeadersAreErrors) {
  std::vector<unsigned char> png = EncodePngBytes(Random(16, 16, CV_8UC3, 1));
  std::vector<unsigned char> bad = png;
  for (size_t i = 40; i < bad.size() - 12; i += 7) bad[i] ^= 0x5A;
  EXPECT_THROW(DecodeImage(bad, "bad.png"), Error);
  // Width 30000 in IHDR: refused from the header by DecodeImageFile.
  std::vector<unsigned char> huge = png;
  huge[16] = 0; huge[17] = 0; huge[18] = 0x75; huge[19] = 0x30;
  const std::string dir = testing::MakeTempDir("codec");
  WriteFileBytes(dir + "/huge.png", huge);
  try {
    DecodeImageFile(dir + "/huge.png");
    FAIL() << "huge header accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("too large"), std::string::npos) << e.what();
  }
}

// The fast decoding path (libdeflate) and libspng agree on every filter type and on damage: one
// flipped bit anywhere in the image data, or a cut file, is an error, never other pixels.
TEST(ImageCodec, DamagedPngsAreErrorsOnEitherPath) {
  for (int type : {CV_8UC1, CV_8UC3, CV_8UC4}) {
    const cv::Mat m = Random(29, 41, type, 100 + type);
    std::vector<unsigned char> cv_png;  // libpng's adaptive filters: all five types appear
    ASSERT_TRUE(cv::imencode(".png", m, cv_png, {cv::IMWRITE_PNG_COMPRESSION, 9}));
    ExpectSame(DecodeImage(cv_png, "cv.png"), m, "OpenCV-written, type " + std::to_string(type));
    for (const std::vector<unsigned char>& good : {cv_png, EncodePngBytes(m)}) {
      for (size_t at = 41; at + 16 < good.size(); at += 97) {
        std::vector<unsigned char> bad = good;
        bad[at] ^= 0x10;
        EXPECT_THROW(DecodeImage(bad, "flipped.png"), Error) << "byte " << at << " of " << good.size();
      }
      const std::vector<unsigned char> cut(good.begin(), good.begin() + good.size() / 2);
      EXPECT_THROW(DecodeImage(cut, "cut.png"), Error);
    }
  }
}

// PNGs libspng refuses although every CRC is right are refused by the fast path too; what it
// skips, the fast path leaves to it.
TEST(ImageCodec, PngsLibspngRefusesStayErrors) {
  const cv::Mat m = Random(8, 8, CV_8UC3, 5);
  const std::vector<unsigned char> good = EncodePngBytes(m);
  auto fix_crc = [](std::vector<unsigned char>& png, size_t chunk) {  // chunk: offset of its length
    const uint32_t len = uint32_t(png[chunk]) << 24 | png[chunk + 1] << 16 | png[chunk + 2] << 8 | png[chunk + 3];
    const uLong crc = crc32(0, png.data() + chunk + 4, len + 4);
    for (int b = 0; b < 4; ++b) png[chunk + 8 + len + b] = static_cast<unsigned char>(crc >> (24 - 8 * b));
  };
  for (int byte : {26, 27}) {  // compression method, filter method
    std::vector<unsigned char> bad = good;
    bad[byte] = 1;
    fix_crc(bad, 8);
    EXPECT_THROW(DecodeImage(bad, "method.png"), Error) << "IHDR byte " << byte;
  }
  // An unknown ancillary chunk ("abcd", reserved bit set) with a right CRC before IDAT: the fast
  // path leaves it to libspng, which skips it.
  std::vector<unsigned char> odd(good.size() + 12, 0);
  std::memcpy(odd.data(), good.data(), 33);
  std::memcpy(odd.data() + 37, "abcd", 4);
  std::memcpy(odd.data() + 45, good.data() + 33, good.size() - 33);
  fix_crc(odd, 33);
  ExpectSame(DecodeImage(odd, "odd.png"), m, "unknown ancillary chunk");
  ExpectSame(DecodeImage(good, "good.png"), m, "the file before the damage");
}

}  // namespace
}  // namespace fa
