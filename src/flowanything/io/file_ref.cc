#include "flowanything/io/file_ref.h"

#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/util/error.h"
#include "flowanything/util/path.h"

namespace fa {
namespace {

constexpr uint64_t kMaxFlowBytes = uint64_t{1} << 30;

}  // namespace

FileRef FileRef::File(const std::string& path) { return FileRef{path, -1, 0, ""}; }

FileRef FileRef::Member(const std::string& tar, const TarMember& m) { return FileRef{tar, m.offset, m.size, m.name}; }

std::string FileRef::Describe() const { return IsMember() ? path + ":" + member : path; }


std::vector<unsigned char> ReadFileRefBytes(const FileRef& ref, uint64_t max_bytes) {
  if (!ref.IsMember()) return ReadFileBytes(ref.path, max_bytes);
  return ReadFileRange(ref.path, ref.offset, ref.size, max_bytes, ref.Describe());
}

cv::Mat DecodeImageRef(const FileRef& ref) {
  if (!ref.IsMember()) return DecodeImageFile(ref.path);
  return DecodeImageBytes(ReadFileRefBytes(ref, kMaxImageFileBytes), ref.Describe());
}

cv::Mat3b ReadPhotoRef(const FileRef& ref) {
  if (!ref.IsMember()) return ReadPhoto(ref.path);
  return PhotoFromDecoded(DecodeImageRef(ref), ref.Describe());
}

FlowField ReadFlowRef(const FileRef& ref) {
  if (!ref.IsMember()) return ReadFlowFile(ref.path);
  const std::string what = ref.Describe();
  FlowField f;
  switch (FlowFormatOf(what)) {  // the extensions of flow_formats.h
    case FlowFileFormat::kKittiPng: return DecodeKittiFlow(ReadFileRefBytes(ref, kMaxImageFileBytes), what);
    case FlowFileFormat::kFlo: f.flow = DecodeFlo(ReadFileRefBytes(ref, kMaxFlowBytes), what); break;
    case FlowFileFormat::kNpy: f.flow = DecodeNpyFlow(ReadFileRefBytes(ref, kMaxFlowBytes), what); break;
    case FlowFileFormat::kPfm:
    case FlowFileFormat::kFlo5: throw FileError(what, "flow members of a tar must be .flo, .png (KITTI) or .npy");
  }
  f.valid = KnownFlowMask(f.flow);
  return f;
}

cv::Mat1b ReadMaskRef(const FileRef& ref) {
  if (!ref.IsMember()) return ReadMaskFile(ref.path);
  return MaskFromDecoded(DecodeImageRef(ref));
}

}  // namespace fa
