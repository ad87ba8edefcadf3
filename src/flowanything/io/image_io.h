#pragma once
// Reading photos and writing PNGs. Photos come back as 8-bit 3-channel BGR (OpenCV's order):
// grey is replicated, an alpha channel dropped, 16 bits reduced to 8; each such conversion is
// reported through `note` so the CLI can say it once.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {

// Decodes a PNG/JPEG/other OpenCV-readable file (io/image_codec.h: pixels as OpenCV's
// IMREAD_UNCHANGED) with checks: missing, empty, truncated (PNG without IEND, JPEG without EOI),
// undecodable, or absurd dimensions (checked from the header, before decoding) all throw fa::Error
// naming the file. With `max_megapixels` > 0, an image of more pixels is refused too (from the
// header when it is PNG/JPEG, so memory for the pixels is never allocated).
cv::Mat DecodeImageFile(const std::string& path, std::vector<unsigned char>* bytes = nullptr, double max_megapixels = 0);
// The same checks and decoding for bytes already read (a tar member): `what` names them in errors.
cv::Mat DecodeImageBytes(const std::vector<unsigned char>& bytes, const std::string& what, double max_megapixels = 0);

// With `png`: when the file is a PNG that needed no conversion, its bytes, which encode exactly the
// returned pixels (the generator then writes img1.png as a copy instead of encoding again).
cv::Mat3b ReadPhoto(const std::string& path, std::string* note = nullptr, std::vector<unsigned char>* png = nullptr,
                    double max_megapixels = 0);

// ReadPhoto's conversion of pixels already decoded (DecodeImageBytes: a tar member) to 8-bit BGR;
// `what` names them in errors, *conversions (when given) gets "grey replicated to 3 channels; ..."
// or "" when none was needed.
cv::Mat3b PhotoFromDecoded(cv::Mat img, const std::string& what, std::string* conversions = nullptr);

// Encodes (our deflate, io/deflate.h) and writes; throws fa::Error naming the file on failure.
void WritePng(const std::string& path, const cv::Mat& image);
// The PNG bytes of an image (lossless; zlib level 1 with Huffman-only coding, which on photos is
// both faster and smaller than the default LZ77 strategy at level 1).
std::vector<unsigned char> EncodePng(const cv::Mat& image);
// The same for masks and label images (few distinct values): much faster and smaller.
std::vector<unsigned char> EncodeMaskPng(const cv::Mat& mask);

// Largest accepted image side, to refuse absurd headers before allocating.
inline constexpr int kMaxImageSide = 16384;
// Largest image file read (PNG/JPEG/... bytes, before decoding).
inline constexpr uint64_t kMaxImageFileBytes = uint64_t{512} << 20;

}  // namespace fa
