#include "flowanything/io/pnm.h"

#include <cctype>
#include <cstring>

#include "flowanything/io/image_io.h"
#include "flowanything/util/error.h"

namespace fa {

bool IsPnm(const std::vector<unsigned char>& b) { return b.size() >= 2 && b[0] == 'P' && (b[1] == '5' || b[1] == '6'); }

cv::Mat DecodePnm(const std::vector<unsigned char>& b, const std::string& what) {
  if (!IsPnm(b)) throw FileError(what, "not a binary PPM/PGM file (no P6/P5 magic)");
  const int channels = b[1] == '6' ? 3 : 1;
  size_t pos = 2;
  // Three decimal numbers (width, height, maxval), separated by whitespace and '#' comments.
  auto number = [&]() -> long {
    while (pos < b.size()) {
      if (std::isspace(b[pos])) {
        ++pos;
      } else if (b[pos] == '#') {
        while (pos < b.size() && b[pos] != '\n') ++pos;
      } else {
        break;
      }
    }
    if (pos >= b.size() || !std::isdigit(b[pos])) throw FileError(what, "malformed PPM header");
    long v = 0;
    while (pos < b.size() && std::isdigit(b[pos])) {
      v = v * 10 + (b[pos++] - '0');
      if (v > 1000000) throw FileError(what, "malformed PPM header (number too large)");
    }
    return v;
  };
  const long w = number(), h = number(), maxval = number();
  if (pos >= b.size() || !std::isspace(b[pos])) throw FileError(what, "malformed PPM header");
  ++pos;  // the single whitespace byte before the pixels
  if (w < 1 || h < 1 || w > kMaxImageSide || h > kMaxImageSide)
    throw FileError(what, "absurd PPM dimensions " + std::to_string(w) + "x" + std::to_string(h));
  if (maxval < 1 || maxval > 65535) throw FileError(what, "PPM maxval " + std::to_string(maxval) + " is outside 1..65535");
  const int bytes_per_sample = maxval > 255 ? 2 : 1;
  const size_t need = static_cast<size_t>(w) * h * channels * bytes_per_sample;
  if (b.size() - pos < need)
    throw FileError(what, "truncated PPM (" + std::to_string(b.size() - pos) + " bytes of pixels, need " + std::to_string(need) + ")");
  const unsigned char* p = b.data() + pos;
  if (bytes_per_sample == 1) {
    cv::Mat out(static_cast<int>(h), static_cast<int>(w), CV_8UC(channels));
    for (int y = 0; y < out.rows; ++y) std::memcpy(out.ptr(y), p + static_cast<size_t>(y) * w * channels, static_cast<size_t>(w) * channels);
    return out;
  }
  cv::Mat out(static_cast<int>(h), static_cast<int>(w), CV_16UC(channels));
  for (int y = 0; y < out.rows; ++y) {
    uint16_t* row = out.ptr<uint16_t>(y);
    for (long i = 0; i < w * channels; ++i, p += 2) row[i] = static_cast<uint16_t>(p[0] << 8 | p[1]);
  }
  return out;
}

}  // namespace fa
