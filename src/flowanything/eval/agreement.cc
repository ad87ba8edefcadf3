#include "flowanything/eval/agreement.h"

#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

namespace fa {

cv::Mat3f WarpToSource(const cv::Mat3b& img2, const cv::Mat2f& flow) {
  cv::Mat2f map(flow.size());
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x) map(y, x) = cv::Vec2f(x + flow(y, x)[0], y + flow(y, x)[1]);
  cv::Mat3f src, out;
  img2.convertTo(src, CV_32F);
  cv::remap(src, out, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return out;
}

double MaskedPsnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat1b& mask) {
  cv::Mat af, bf;
  a.convertTo(af, CV_64F);
  b.convertTo(bf, CV_64F);
  const int c = af.channels();
  double se = 0;
  long n = 0;
  for (int y = 0; y < af.rows; ++y) {
    const double* pa = af.ptr<double>(y);
    const double* pb = bf.ptr<double>(y);
    for (int x = 0; x < af.cols; ++x) {
      if (!mask(y, x)) continue;
      for (int k = 0; k < c; ++k) {
        const double d = pa[x * c + k] - pb[x * c + k];
        se += d * d;
      }
      n += c;
    }
  }
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  if (se == 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(255.0 * 255.0 / (se / n));
}

double AgreementPsnr(const cv::Mat3b& img1, const cv::Mat3b& img2, const cv::Mat2f& flow,
                     const cv::Mat1b& valid, const cv::Mat1b& occ) {
  const cv::Mat3f warped = WarpToSource(img2, flow);
  cv::Mat1b mask = valid & (occ == 0);
  return MaskedPsnr(img1, warped, mask);
}

}  // namespace fa
