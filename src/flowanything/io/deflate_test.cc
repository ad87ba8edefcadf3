// The zlib-stream encoder of the PNG writer: zlib's own inflate must give back every input byte,
// for inputs that exercise stored blocks, runs across block ends, one-symbol blocks and long
// Huffman codes.
#include "flowanything/io/deflate.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdint>
#include <random>
#include <string>

namespace fa {
namespace {

// Inflates `z` with zlib and expects exactly `want`.
void ExpectInflatesTo(const std::vector<unsigned char>& z, const std::vector<unsigned char>& want, const std::string& what) {
  std::vector<unsigned char> back(want.size() + 16);
  uLongf len = back.size();
  ASSERT_EQ(uncompress(back.data(), &len, z.data(), z.size()), Z_OK) << what;
  ASSERT_EQ(len, want.size()) << what;
  back.resize(len);
  EXPECT_TRUE(back == want) << what;
}

std::vector<unsigned char> Compress(const std::vector<unsigned char>& in) {
  std::vector<unsigned char> z;
  AppendZlibStream(in.data(), in.size(), &z);
  return z;
}

TEST(Deflate, RoundTripsThroughZlib) {
  std::mt19937 rng(7);
  std::vector<std::pair<std::string, std::vector<unsigned char>>> cases;
  cases.push_back({"empty", {}});
  cases.push_back({"one byte", {42}});
  cases.push_back({"constant 1 MB", std::vector<unsigned char>(1 << 20, 0)});
  std::vector<unsigned char> noise(300000);
  for (auto& b : noise) b = static_cast<unsigned char>(rng());
  cases.push_back({"uniform noise (stored blocks)", noise});
  // Geometric symbol frequencies: the unlimited Huffman code would be longer than 15 bits.
  std::vector<unsigned char> skewed;
  for (int s = 0; s < 40; ++s)
    for (int k = 0; k < std::min(1 << 20, 1 << (s / 2)); ++k) skewed.push_back(static_cast<unsigned char>(s * 5 + 1));
  std::shuffle(skewed.begin(), skewed.end(), rng);
  cases.push_back({"skewed frequencies", skewed});
  // Runs of every length 1..600 of varying bytes, crossing the 128 KiB block boundaries.
  std::vector<unsigned char> runs;
  for (int r = 0; runs.size() < 700000; ++r) runs.insert(runs.end(), 1 + (r * 37) % 600, static_cast<unsigned char>(rng() % 3));
  cases.push_back({"runs", runs});
  // Small-alphabet data like a filtered smooth photo.
  std::vector<unsigned char> smooth(500000);
  std::normal_distribution<double> g(0, 3);
  for (auto& b : smooth) b = static_cast<unsigned char>(static_cast<int>(std::lround(g(rng))) & 255);
  cases.push_back({"narrow distribution", smooth});
  // Runs of 3 to 6 (3 is too short to be one) starting at every offset from the stream's start,
  // so that every position of the run finder's 16-byte windows starts one.
  std::vector<unsigned char> short_runs;
  for (int r = 0; short_runs.size() < 400000; ++r) {
    short_runs.insert(short_runs.end(), 3 + r % 4, static_cast<unsigned char>(r % 251));
    short_runs.insert(short_runs.end(), 1 + (r / 4) % 17, static_cast<unsigned char>(rng()));
  }
  cases.push_back({"short runs", short_runs});
  for (size_t n = 1; n <= 40; ++n) cases.push_back({"constant " + std::to_string(n), std::vector<unsigned char>(n, 9)});
  for (const auto& [what, in] : cases) ExpectInflatesTo(Compress(in), in, what);
}

// The encoder appends after what the vector holds, and compresses what compresses.
TEST(Deflate, AppendsAndCompresses) {
  std::vector<unsigned char> out = {1, 2, 3};
  const std::vector<unsigned char> zeros(100000, 0);
  AppendZlibStream(zeros.data(), zeros.size(), &out);
  ASSERT_GT(out.size(), 3u);
  EXPECT_EQ(out[0], 1);
  EXPECT_EQ(out[2], 3);
  EXPECT_LT(out.size(), 2000u);  // 100 kB of one byte: runs of 258
  ExpectInflatesTo(std::vector<unsigned char>(out.begin() + 3, out.end()), zeros, "appended");
  // Noise cannot shrink: stored blocks, a few bytes per 64 KiB over the input.
  std::mt19937 rng(3);
  std::vector<unsigned char> noise(200000);
  for (auto& b : noise) b = static_cast<unsigned char>(rng());
  EXPECT_LE(Compress(noise).size(), noise.size() + 5 * 4 + 16);
}

}  // namespace
}  // namespace fa
