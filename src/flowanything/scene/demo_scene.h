#pragma once
// A built-in RGB-D scene, so the tool runs with no input at all: a textured ground plane seen
// from 1.5 m, a far wall, and three textured boxes at 4, 7 and 12 m. Metric depth, deterministic.
#include <opencv2/core.hpp>

#include "flowanything/geometry/intrinsics.h"

namespace fa {

struct DemoScene {
  cv::Mat3b image;
  cv::Mat1f depth;  // metres
  cv::Mat1i instances;  // the three boxes as instances 1..3 (nearest first), 0 elsewhere
  Intrinsics intrinsics;
};

// variant 0 is the scene above; other variants move the boxes and change every texture, for
// benchmark folders of many different photos.
DemoScene MakeDemoScene(int width = 640, int height = 480, int variant = 0);

// A deterministic multi-scale texture (value noise + checker), 8-bit BGR, used for test scenes.
cv::Mat3b MakeTexture(int width, int height, uint64_t seed);

}  // namespace fa
