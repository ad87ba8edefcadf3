#include "flowanything/render/forward_splat.h"

#include <cmath>
#include <limits>

#include <opencv2/photo.hpp>

namespace fa {

SplatResult ForwardSplat(const cv::Mat3b& image, const cv::Mat1f& depth, const ViewPair& v) {
  const int tw = v.target_width, th = v.target_height;
  cv::Mat1f zbuf(th, tw, std::numeric_limits<float>::infinity());
  SplatResult r{cv::Mat3b(th, tw, cv::Vec3b(0, 0, 0)), cv::Mat1b(th, tw, uchar(0))};
  const cv::Matx33d kinv = v.source.KInv(), kt = v.target.K();
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const double z = depth(y, x);
      if (!(z > 0) || !std::isfinite(z)) continue;
      const cv::Vec3d p = kt * v.motion.Apply(kinv * cv::Vec3d(x, y, 1) * z);
      if (!(p[2] > 0)) continue;
      const int xt = static_cast<int>(std::lround(p[0] / p[2])), yt = static_cast<int>(std::lround(p[1] / p[2]));
      if (xt < 0 || yt < 0 || xt >= tw || yt >= th || p[2] >= zbuf(yt, xt)) continue;
      zbuf(yt, xt) = static_cast<float>(p[2]);
      r.image(yt, xt) = image(y, x);
      r.hit(yt, xt) = 1;
    }
  cv::Mat1b holes = r.hit == 0;
  cv::inpaint(r.image, holes, r.image, 3.0, cv::INPAINT_TELEA);
  return r;
}

}  // namespace fa
