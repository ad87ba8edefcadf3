#pragma once
// Every flow file format of DESIGN.md section 7 behind one reader and one writer, chosen by the
// file's extension. The format-specific code for .flo, KITTI PNG and PFM is in flow_io.h; this
// module adds NumPy .npy and Spring .flo5 and the dispatch, and is what `eval`, `viz` and
// `inspect` read flows with.
//
//   .flo   Middlebury, unknown = |u| or |v| > 1e9 (written as 1e10)
//   .png   KITTI 16-bit RGB, B = valid
//   .pfm   "PF" with (u, v, third) per pixel as FlyingThings stores flow: the third channel is
//          dropped on reading and written as 0; a one-channel "Pf" is not a flow
//   .npy   float32 (or float64) H x W x 2, C or Fortran order; unknown = NaN / inf / > 1e9
//   .flo5  Spring: HDF5 file with a float dataset "flow" of shape H x W x 2 (gzip level 5 when
//          written); unknown = NaN. Needs the HDF5 C library at build time (HaveFlo5()).
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {

enum class FlowFileFormat { kFlo, kKittiPng, kPfm, kNpy, kFlo5 };

// The format an extension names (case-insensitive); throws a FileError naming `path` otherwise.
FlowFileFormat FlowFormatOf(const std::string& path);
// True for the extensions above (no error): for listing folders.
bool IsFlowFileName(const std::string& path);

struct FlowField {
  cv::Mat2f flow;   // (u, v) in pixels
  cv::Mat1b valid;  // 1 where the file holds a flow (KITTI's B channel, else a finite value <= 1e9)
};

// Reads any of the formats; every problem is a fa::Error of one line naming `path`.
FlowField ReadFlowFile(const std::string& path);
// Writes by extension; pixels with valid == 0 get the format's "unknown" (1e10, B = 0, NaN).
void WriteFlowFile(const std::string& path, const cv::Mat2f& flow, const cv::Mat1b& valid = cv::Mat1b());
// Writes in `format` whatever the path's extension (a temporary NAME.partial of io/file.h).
void WriteFlowFile(const std::string& path, FlowFileFormat format, const cv::Mat2f& flow, const cv::Mat1b& valid = cv::Mat1b());

// The bytes of a file already read (a tar member), `what` naming them in errors, which are the
// path readers' (these are what ReadFlo and ReadKittiFlow of flow_io.h decode with).
// Middlebury .flo: the flow as stored (unknown pixels keep their 1e10; KnownFlowMask marks them).
cv::Mat2f DecodeFlo(const std::vector<unsigned char>& bytes, const std::string& what);
// KITTI 16-bit PNG, with io/image_io.h DecodeImageBytes's checks (truncated, absurd size); valid = B.
FlowField DecodeKittiFlow(const std::vector<unsigned char>& bytes, const std::string& what);

// A mask image (PNG or any 8/16-bit image OpenCV reads): 1 where any channel is non-zero.
cv::Mat1b ReadMaskFile(const std::string& path);
// The same of pixels already decoded (io/image_io.h DecodeImageBytes: a tar member).
cv::Mat1b MaskFromDecoded(const cv::Mat& image);

// NumPy .npy (format versions 1-3).
std::vector<unsigned char> EncodeNpyFlow(const cv::Mat2f& flow, const cv::Mat1b& valid = cv::Mat1b());
cv::Mat2f DecodeNpyFlow(const std::vector<unsigned char>& bytes, const std::string& path);
cv::Mat2f ReadNpyFlow(const std::string& path);

// PFM flow: "PF" with (u, v, 0).
std::vector<unsigned char> EncodePfmFlow(const cv::Mat2f& flow, const cv::Mat1b& valid = cv::Mat1b());
cv::Mat2f ReadPfmFlow(const std::string& path);

// Spring .flo5. Without HDF5 in the build both throw a fa::Error saying so.
// .flo5 is read and written by the HDF5 plugin (libflowanything_hdf5.so), opened on first use.
bool HaveFlo5();
cv::Mat2f ReadFlo5(const std::string& path);
void WriteFlo5(const std::string& path, const cv::Mat2f& flow, const cv::Mat1b& valid = cv::Mat1b());

// The HDF5 plugin's table: `extern "C" const Hdf5PluginApi* fa_hdf5_plugin_api()`. Errors come
// back as a message naming the file.
inline constexpr int kHdf5PluginVersion = 1;
struct Hdf5PluginApi {
  int version = kHdf5PluginVersion;
  bool (*read)(const std::string& path, cv::Mat2f* flow, std::string* error) = nullptr;
  bool (*write)(const std::string& path, const cv::Mat2f& flow_with_nan_unknowns, std::string* error) = nullptr;
};

}  // namespace fa
