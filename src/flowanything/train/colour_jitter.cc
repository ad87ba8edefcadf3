#include "flowanything/train/colour_jitter.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace fa::train {
namespace {

// Pillow's ImagingBlend for 8-bit images: float arithmetic, clamped, truncated.
inline uchar Blend(int in1, int in2, float alpha) {
  const float temp = static_cast<float>(in1) + alpha * static_cast<float>(in2 - in1);
  if (temp <= 0.f) return 0;
  if (temp >= 255.f) return 255;
  return static_cast<uchar>(temp);
}

inline int Clip8(int v) { return v < 0 ? 0 : v > 255 ? 255 : v; }

// Pillow Convert.c rgb2hsv_row.
inline void RgbToHsv(const uchar* in, uchar* out) {
  const uchar r = in[0], g = in[1], b = in[2];
  const uchar maxc = std::max(r, std::max(g, b)), minc = std::min(r, std::min(g, b));
  out[2] = maxc;
  if (minc == maxc) {
    out[0] = out[1] = 0;
    return;
  }
  const float cr = static_cast<float>(maxc - minc);
  const float s = cr / static_cast<float>(maxc);
  const float rc = static_cast<float>(maxc - r) / cr, gc = static_cast<float>(maxc - g) / cr,
              bc = static_cast<float>(maxc - b) / cr;
  float h;
  if (r == maxc) h = bc - gc;
  else if (g == maxc) h = static_cast<float>(2.0 + rc - bc);  // double, as in C
  else h = static_cast<float>(4.0 + gc - rc);
  h = static_cast<float>(std::fmod(h / 6.0 + 1.0, 1.0));
  out[0] = static_cast<uchar>(Clip8(static_cast<int>(h * 255.0)));
  out[1] = static_cast<uchar>(Clip8(static_cast<int>(s * 255.0)));
}

// Pillow Convert.c hsv2rgb.
inline void HsvToRgb(const uchar* in, uchar* out) {
  const uchar h = in[0], s = in[1], v = in[2];
  if (s == 0) {
    out[0] = out[1] = out[2] = v;
    return;
  }
  const int i = static_cast<int>(std::floor(static_cast<float>(h) * 6.0 / 255.0));
  const float f = static_cast<float>(static_cast<float>(h) * 6.0 / 255.0 - static_cast<float>(i));
  const float fs = static_cast<float>(static_cast<float>(s) / 255.0);
  const uchar p = static_cast<uchar>(Clip8(static_cast<int>(std::round(static_cast<float>(v) * (1.0 - fs)))));
  const uchar q = static_cast<uchar>(Clip8(static_cast<int>(std::round(static_cast<float>(v) * (1.0 - fs * f)))));
  const uchar t = static_cast<uchar>(Clip8(static_cast<int>(std::round(static_cast<float>(v) * (1.0 - fs * (1.0 - f))))));
  switch (i % 6) {
    case 0: out[0] = v, out[1] = t, out[2] = p; break;
    case 1: out[0] = q, out[1] = v, out[2] = p; break;
    case 2: out[0] = p, out[1] = v, out[2] = t; break;
    case 3: out[0] = p, out[1] = q, out[2] = v; break;
    case 4: out[0] = t, out[1] = p, out[2] = v; break;
    default: out[0] = v, out[1] = p, out[2] = q; break;
  }
}

}  // namespace

ColorJitterParams DrawColorJitter(Rng& rng, double brightness, double contrast, double saturation, double hue) {
  ColorJitterParams p;
  for (int i = 3; i > 0; --i) {  // Fisher-Yates (torch.randperm(4))
    const int j = static_cast<int>(rng.Uniform01() * (i + 1));
    std::swap(p.order[i], p.order[j]);
  }
  p.brightness = rng.Uniform(std::max(0.0, 1 - brightness), 1 + brightness);
  p.contrast = rng.Uniform(std::max(0.0, 1 - contrast), 1 + contrast);
  p.saturation = rng.Uniform(std::max(0.0, 1 - saturation), 1 + saturation);
  p.hue = rng.Uniform(-hue, hue);
  return p;
}

void AdjustBrightness(cv::Mat3b& rgb, double factor) {
  const float a = static_cast<float>(factor);
  for (int y = 0; y < rgb.rows; ++y) {
    uchar* p = rgb.ptr<uchar>(y);
    for (int i = 0; i < rgb.cols * 3; ++i) p[i] = Blend(0, p[i], a);
  }
}

void AdjustContrast(cv::Mat3b& rgb, double factor) {
  // ImageEnhance.Contrast: the degenerate image is the mean of the L image, int(mean + 0.5).
  int64_t sum = 0;
  for (int y = 0; y < rgb.rows; ++y) {
    const cv::Vec3b* p = rgb[y];
    for (int x = 0; x < rgb.cols; ++x) sum += PilLuma(p[x][0], p[x][1], p[x][2]);
  }
  const int mean = static_cast<int>(static_cast<double>(sum) / static_cast<double>(rgb.total()) + 0.5);
  const float a = static_cast<float>(factor);
  for (int y = 0; y < rgb.rows; ++y) {
    uchar* p = rgb.ptr<uchar>(y);
    for (int i = 0; i < rgb.cols * 3; ++i) p[i] = Blend(mean, p[i], a);
  }
}

void AdjustSaturation(cv::Mat3b& rgb, double factor) {
  const float a = static_cast<float>(factor);
  for (int y = 0; y < rgb.rows; ++y) {
    cv::Vec3b* p = rgb[y];
    for (int x = 0; x < rgb.cols; ++x) {
      const int l = PilLuma(p[x][0], p[x][1], p[x][2]);
      for (int c = 0; c < 3; ++c) p[x][c] = Blend(l, p[x][c], a);
    }
  }
}

void AdjustHue(cv::Mat3b& rgb, double hue_factor) {
  // torchvision: np_h += np.uint8(hue_factor * 255); the float -> uint8 cast truncates toward zero
  // and wraps negative values modulo 256 (numpy on x86).
  const int shift = ((static_cast<int>(std::trunc(hue_factor * 255)) % 256) + 256) % 256;
  for (int y = 0; y < rgb.rows; ++y) {
    cv::Vec3b* p = rgb[y];
    for (int x = 0; x < rgb.cols; ++x) {
      uchar hsv[3];
      RgbToHsv(p[x].val, hsv);
      hsv[0] = static_cast<uchar>((hsv[0] + shift) & 0xFF);
      HsvToRgb(hsv, p[x].val);
    }
  }
}

void ApplyColorJitter(cv::Mat3b& rgb, const ColorJitterParams& params) {
  for (int fn : params.order) {
    switch (fn) {
      case 0: AdjustBrightness(rgb, params.brightness); break;
      case 1: AdjustContrast(rgb, params.contrast); break;
      case 2: AdjustSaturation(rgb, params.saturation); break;
      default: AdjustHue(rgb, params.hue); break;
    }
  }
}

}  // namespace fa::train
