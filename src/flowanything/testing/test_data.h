#pragma once
// Helpers for tests: where the shared real data lives, and temporary folders.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowanything/util/error.h"

namespace fa::testing {

// ../shared/data relative to the project root, or "" if absent (tests then skip, saying why).
std::string SharedDataDir();
// A fresh empty folder under the system temp dir, unique per call.
std::string MakeTempDir(const std::string& tag);
// A flow field of uniform random (u, v) in [-scale, scale], deterministic in `seed`.
cv::Mat2f RandomFlow(int width, int height, double scale, uint64_t seed);
// True if a and b have the same size, type and bytes (for float images: the same bits).
bool SameBits(const cv::Mat& a, const cv::Mat& b);
// A PNG that claims width x height pixels (a real IHDR) but holds only a few bytes of image data:
// for checks that must refuse it from the header, before decoding.
std::vector<unsigned char> PngClaimingSize(uint32_t width, uint32_t height);
// Runs the flowanything CLI binary with `args`; returns its exit status; stderr goes to *err.
int RunCliBinary(const std::string& args, std::string* err = nullptr);
// The OptionError f() throws, or none when it throws none (other exceptions pass through).
inline std::optional<OptionError> OptionErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const OptionError& e) {
    return e;
  }
  return std::nullopt;
}

}  // namespace fa::testing

#define FA_REQUIRE_SHARED_DATA(dir)                                                \
  const std::string dir = ::fa::testing::SharedDataDir();                          \
  if (dir.empty()) GTEST_SKIP() << "../shared/data is absent: real-data test skipped"
