#pragma once
// Binary PPM / PGM (P6 / P5), as FlyingChairs stores its frames (data/NNNNN_img1.ppm). Decoded here
// rather than through OpenCV's imgcodecs plugin so that reading them needs no plugin;
// io/image_codec.h DecodeImage uses it for P5 / P6 data.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {

// True when `bytes` start like a P5 or P6 file.
bool IsPnm(const std::vector<unsigned char>& bytes);

// The pixels in the file's channel order: P6 gives RGB (not OpenCV's BGR), P5 one channel; 8-bit for
// maxval <= 255, 16-bit (big-endian on disk) otherwise, the samples as stored (not rescaled by
// maxval). Throws fa::Error naming `what` for a bad header, an absurd size (over io/image_io.h
// kMaxImageSide) or truncated data.
cv::Mat DecodePnm(const std::vector<unsigned char>& bytes, const std::string& what);

}  // namespace fa
