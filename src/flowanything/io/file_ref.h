#pragma once
// Where one file of a dataset sample is: a file on disk, or a member of a tar (a webdataset shard)
// read in place by its byte range, never extracted. The readers decode the bytes with the codecs
// of io/ (image_io.h, flow_formats.h), so a member and the same file on disk read alike; errors
// name the file, or "TAR:MEMBER" (FileRef::Describe).
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowanything/io/flow_formats.h"
#include "flowanything/io/tar_reader.h"

namespace fa {

struct FileRef {
  std::string path;     // the file on disk, or the tar holding the member; "" = no file
  int64_t offset = -1;  // >= 0: a member of the tar at `path`, bytes [offset, offset + size)
  int64_t size = 0;     // the member's size in bytes (members only)
  std::string member;   // the member's name (members only: messages and the decoder's format)

  static FileRef File(const std::string& path);  // a file on disk ("" stays no file)
  static FileRef Member(const std::string& tar, const TarMember& m);  // a member of the tar at `tar`
  bool empty() const { return path.empty(); }
  bool IsMember() const { return offset >= 0; }
  std::string Describe() const;  // "path" or "path:member"
  bool operator==(const FileRef&) const = default;
};

// The bytes of the file or member, at most `max_bytes` of them (more is a fa::Error naming it).
std::vector<unsigned char> ReadFileRefBytes(const FileRef& ref, uint64_t max_bytes);

// An image as io/image_io.h DecodeImageFile decodes it (OpenCV's channel order, with its checks).
cv::Mat DecodeImageRef(const FileRef& ref);
// A photo as io/image_io.h ReadPhoto reads it: 8-bit BGR.
cv::Mat3b ReadPhotoRef(const FileRef& ref);
// A flow field as io/flow_formats.h ReadFlowFile reads it; members may be .flo, .png (KITTI) or .npy.
FlowField ReadFlowRef(const FileRef& ref);
// A mask as io/flow_formats.h ReadMaskFile reads it: 1 where any channel is non-zero.
cv::Mat1b ReadMaskRef(const FileRef& ref);

}  // namespace fa
