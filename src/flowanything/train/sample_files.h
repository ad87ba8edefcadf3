#pragma once
// Training's image reading: the files a SampleRef names, on disk or as members of a webdataset tar
// (read in place), as 8-bit RGB. Flows and masks are read with io/file_ref.h. Errors name the file
// (FileRef::Describe) and the problem.
#include <opencv2/core.hpp>

#include "flowanything/io/file_ref.h"

namespace fa::train {

// An image as 8-bit RGB: PNG, JPEG, binary PPM/PGM (FlyingChairs) or, through the OpenCV codecs
// plugin, other formats. Grey is tiled to 3 channels, alpha dropped, 16-bit reduced to 8-bit by
// rounding v / 257 (RAFT's PIL + astype(uint8) would wrap instead; no official dataset needs it).
// Truncated PNG / JPEG data is an error.
cv::Mat3b LoadImageRgb(const FileRef& ref);

}  // namespace fa::train
