#pragma once
// Image codecs without OpenCV's imgcodecs (which links GDAL and a hundred libraries, ~0.3 s per
// process): PNG decoding through libdeflate (8-bit grey/RGB/RGBA) or libspng (every other PNG),
// PNG encoding through our own deflate (io/deflate.h), JPEG through libjpeg-turbo, binary PPM / PGM
// (P6 / P5) through io/pnm.h, all faster. Other formats (TIFF, BMP, WebP, EXR, ASCII PNM...) go
// through a plugin opened on first use (libflowanything_cvcodecs.so, OpenCV imgcodecs). Decoded
// pixels follow OpenCV's IMREAD_UNCHANGED exactly: native channel count (grey 1; grey+alpha, or any
// image with a tRNS transparency chunk, 4), BGR(A) order, 8 or 16 bits, no EXIF rotation, no gamma
// (PPM / PGM samples come as stored, which is OpenCV's reading for maxval 255 and 65535).
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {

struct ImageHeader {
  int width = 0, height = 0;
  int channels = 0;  // as decoded
  int depth = 0;     // CV_8U or CV_16U
};

// The header of a PNG or JPEG, read without decoding pixels; false for other formats (or a broken
// header). Lets callers refuse absurd sizes before allocating.
bool PeekImageHeader(const unsigned char* data, size_t size, ImageHeader* header);

// Decodes `bytes`; `what` names the source in errors (a path). Throws fa::Error naming it when the
// data is not a readable image.
cv::Mat DecodeImage(const std::vector<unsigned char>& bytes, const std::string& what);

// How a PNG is compressed (io/deflate.h: runs + one Huffman table per block); the decoded pixels
// are the same either way.
enum class PngContent {
  kPhoto,  // Up filter: a 640x480 rendered view in 2.8 ms (zlib's Huffman-only took 6.9 ms for
           // the same size)
  kMask,   // few distinct values (0/255 masks): no filter, so that rows are runs
};
// PNG of an 8- or 16-bit image with 1, 3 (BGR) or 4 (BGRA) channels.
std::vector<unsigned char> EncodePngBytes(const cv::Mat& image, PngContent content = PngContent::kPhoto);
// JPEG of an 8-bit grey or BGR image at `quality` (1..100), 4:2:0 chroma.
std::vector<unsigned char> EncodeJpegBytes(const cv::Mat& image, int quality);

// The plugin codecs (OpenCV imgcodecs): a file of any format OpenCV writes, by the extension of
// `ext` (".tif", ".exr", ...). Throws fa::Error when the plugin is missing or encoding fails.
std::vector<unsigned char> EncodeWithPlugin(const cv::Mat& image, const std::string& ext);

// The plugin's codec table: `extern "C" const CvCodecsPluginApi* fa_cvcodecs_plugin_api()`. The
// same plugin carries the other OpenCV parts that link imgcodecs, behind their own doors:
// estimation/cv_flow.h (videoio, DeepFlow) and scene/graph_segmentation.h (ximgproc).
inline constexpr const char* kCvCodecsPluginFile = "libflowanything_cvcodecs.so";
inline constexpr int kCvCodecsPluginVersion = 4;
struct CvCodecsPluginApi {
  int version = kCvCodecsPluginVersion;
  // Returns false (and leaves *out empty) when OpenCV cannot decode the bytes; *error gets its message.
  bool (*decode)(const std::vector<unsigned char>& bytes, cv::Mat* out, std::string* error) = nullptr;
  bool (*encode)(const std::string& ext, const cv::Mat& image, std::vector<unsigned char>* out, std::string* error) = nullptr;
};

// The plugin's table, or nullptr with *why set.
const CvCodecsPluginApi* CvCodecsPlugin(std::string* why);

}  // namespace fa
