#pragma once
// Reading the files a SampleRef names, on disk or as members of a webdataset tar (read in place):
// images as 8-bit RGB, flow fields with the mask of known pixels, masks. Errors name the file
// (FileRef::Describe) and the problem.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flowanything/io/flow_formats.h"
#include "flowanything/train/flow_datasets.h"

namespace fa::train {

// The bytes of a file or tar member, at most `max_bytes` of them.
std::vector<unsigned char> ReadRefBytes(const FileRef& ref, uint64_t max_bytes);

// An image as 8-bit RGB: PNG, JPEG, binary PPM/PGM (FlyingChairs) or, through the OpenCV codecs
// plugin, other formats. Grey is tiled to 3 channels, alpha dropped, 16-bit reduced to 8-bit by
// rounding v / 257 (RAFT's PIL + astype(uint8) would wrap instead; no official dataset needs it).
// Truncated PNG / JPEG data is an error.
cv::Mat3b LoadImageRgb(const FileRef& ref);

// A flow file by its extension (.flo, .png KITTI, .pfm, .npy, .flo5; inside a tar .flo, .png, .npy):
// `valid` is KITTI's B channel for .png, else the pixels holding a finite value of at most 1e9.
FlowField LoadFlowRef(const FileRef& ref);

// A mask image: 1 where any channel is non-zero.
cv::Mat1b LoadMaskRef(const FileRef& ref);

}  // namespace fa::train
