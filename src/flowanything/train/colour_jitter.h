#pragma once
// torchvision's ColorJitter on PIL images, as the official augmentors use it: brightness, contrast,
// saturation and hue factors drawn once, the four applied in a random order, each step a PIL
// operation on uint8 RGB. The PIL arithmetic is reproduced (Pillow libImaging Blend.c, Convert.c):
//   brightness  blend with black:                     out = trunc(f * in)
//   contrast    blend with the mean of the L image:   out = trunc(m + f * (in - m)), m = int(mean(L) + 0.5)
//   saturation  blend with the L image (per pixel):   out = trunc(L + f * (in - L))
//   hue         RGB -> HSV (8-bit), H += uint8(h * 255) modulo 256, HSV -> RGB
// with L = (19595 R + 38470 G + 7471 B + 0x8000) >> 16 and results clamped to 0..255. The random
// draws come from fa::Rng (torch's generator is not reproduced).
#include <array>

#include <opencv2/core.hpp>

#include "flowanything/util/rng.h"

namespace fa::train {

struct ColorJitterParams {
  std::array<int, 4> order = {0, 1, 2, 3};  // 0 brightness, 1 contrast, 2 saturation, 3 hue
  double brightness = 1, contrast = 1, saturation = 1, hue = 0;
};

// ColorJitter(brightness, contrast, saturation, hue).get_params: a permutation of the four, then
// factors in [max(0, 1 - b), 1 + b] (likewise c, s) and hue in [-hue, hue].
ColorJitterParams DrawColorJitter(Rng& rng, double brightness, double contrast, double saturation, double hue);

// Applies the jitter in place to an RGB image.
void ApplyColorJitter(cv::Mat3b& rgb, const ColorJitterParams& params);

// The single PIL steps (exposed for tests).
void AdjustBrightness(cv::Mat3b& rgb, double factor);
void AdjustContrast(cv::Mat3b& rgb, double factor);
void AdjustSaturation(cv::Mat3b& rgb, double factor);
void AdjustHue(cv::Mat3b& rgb, double hue_factor);  // hue_factor in [-0.5, 0.5]
// PIL's RGB -> L.
inline int PilLuma(int r, int g, int b) { return (r * 19595 + g * 38470 + b * 7471 + 0x8000) >> 16; }

}  // namespace fa::train
