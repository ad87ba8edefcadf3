#pragma once
// The image pairs `flowanything flow` estimates: one pair, two folders matched by file name, a list
// file of pairs, consecutive frames of a folder, or consecutive frames of a video.
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {

struct FlowPairInput {
  std::string name;          // output stem: the first image's stem, or "frame_000012"
  std::string img1, img2;    // paths; empty for video frames
  int frame1 = -1, frame2 = -1;  // video: frame indices
};

// Two folders: images of the same file name in both, sorted. Throws fa::Error for none.
std::vector<FlowPairInput> PairsFromFolders(const std::string& dir1, const std::string& dir2);
// A text file with "IMG1 IMG2" per line (# comments, blank lines skipped; relative to the cwd).
std::vector<FlowPairInput> PairsFromList(const std::string& list);
// Consecutive images of a folder (sorted by name): (0,1), (1,2), ...
std::vector<FlowPairInput> PairsFromFrames(const std::string& dir);
// Consecutive frames of a video (OpenCV VideoCapture, in the codecs plugin); frames are returned.
std::vector<FlowPairInput> PairsFromVideo(const std::string& path, std::vector<cv::Mat>* frames);

}  // namespace fa
