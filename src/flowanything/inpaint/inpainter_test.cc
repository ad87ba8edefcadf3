#include "flowanything/inpaint/inpainter.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "flowanything/scene/demo_scene.h"

namespace fa {
namespace {

TEST(Inpainter, EachFillsEveryHolePixelAndChangesNoOther) {
  // A smooth image (so every method's fill lands near the truth) with sentinel holes.
  cv::Mat3b truth(120, 160);
  for (int y = 0; y < truth.rows; ++y)
    for (int x = 0; x < truth.cols; ++x) truth(y, x) = cv::Vec3b(60 + x / 2, 90 + y / 3, 120);
  cv::Mat1b hole(truth.size(), uchar(0));
  cv::circle(hole, {50, 60}, 12, 1, cv::FILLED);
  hole(cv::Rect(0, 0, 160, 4)).setTo(1);  // a band at the border, as when content enters the frame
  cv::Mat3b input = truth.clone();
  input.setTo(cv::Scalar(255, 0, 255), hole);
  const cv::Mat1f depth(truth.size(), 5.f);
  for (const std::string name : {"pullpush", "telea", "ns", "depth"}) {
    const cv::Mat3b out = MakeInpainter(name)->Fill(input, hole, depth);
    cv::Mat1b changed;
    cv::Mat diff;
    cv::absdiff(out, input, diff);
    cv::cvtColor(diff, changed, cv::COLOR_BGR2GRAY);
    EXPECT_EQ(cv::countNonZero(changed & (hole == 0)), 0) << name << " changed a pixel outside the holes";
    // Every hole pixel is filled: near the smooth truth, far from the sentinel.
    cv::Mat err;
    cv::absdiff(out, truth, err);
    cv::Mat1b bad(hole.size(), uchar(0));
    for (int y = 0; y < hole.rows; ++y)
      for (int x = 0; x < hole.cols; ++x)
        if (hole(y, x)) {
          // Filled: nearer the smooth truth than the sentinel colour.
          bad(y, x) = cv::norm(cv::Vec3d(out(y, x)) - cv::Vec3d(truth(y, x))) >=
                      cv::norm(cv::Vec3d(out(y, x)) - cv::Vec3d(255, 0, 255));
        }
    EXPECT_EQ(cv::countNonZero(bad), 0) << name << " left hole pixels unfilled";
  }
}

TEST(Inpainter, DepthAwareFillTakesColourOnlyFromTheFarSide) {
  // A hole between a near red surface (left, depth 2) and a far blue one (right, depth 10).
  cv::Mat3b img(60, 90, cv::Vec3b(255, 0, 0));
  img(cv::Rect(0, 0, 40, 60)).setTo(cv::Scalar(0, 0, 255));
  cv::Mat1f depth(img.size(), 10.f);
  depth(cv::Rect(0, 0, 40, 60)).setTo(2.f);
  cv::Mat1b hole(img.size(), uchar(0));
  hole(cv::Rect(40, 10, 15, 40)).setTo(1);
  depth.setTo(0, hole);
  const cv::Mat3b far = MakeInpainter("depth")->Fill(img, hole, depth);
  const cv::Mat3b plain = MakeInpainter("pullpush")->Fill(img, hole, depth);
  for (int y = 10; y < 50; ++y)
    for (int x = 40; x < 55; ++x) {
      EXPECT_EQ(far(y, x), cv::Vec3b(255, 0, 0)) << x << "," << y;  // pure far colour
    }
  EXPECT_GT(plain(30, 41)[2], 50) << "a plain fill mixes the near colour in (the property above is not trivial)";
}

}  // namespace
}  // namespace fa
