#include "flowanything/inpaint/inpainter.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "flowanything/inpaint/layered_fill.h"
#include "flowanything/scene/demo_scene.h"
#include "flowanything/util/error.h"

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
  for (const std::string name : {"layered", "pullpush", "telea", "ns", "depth"}) {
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
  const cv::Mat3b layered = MakeInpainter("layered")->Fill(img, hole, depth);
  for (int y = 10; y < 50; ++y)
    for (int x = 40; x < 55; ++x) EXPECT_LT(layered(y, x)[2], 20) << "layered took near colour at " << x << "," << y;
  const cv::Mat3b far = MakeInpainter("depth")->Fill(img, hole, depth);
  const cv::Mat3b plain = MakeInpainter("pullpush")->Fill(img, hole, depth);
  for (int y = 10; y < 50; ++y)
    for (int x = 40; x < 55; ++x) {
      EXPECT_EQ(far(y, x), cv::Vec3b(255, 0, 0)) << x << "," << y;  // pure far colour
    }
  EXPECT_GT(plain(30, 41)[2], 50) << "a plain fill mixes the near colour in (the property above is not trivial)";
}

TEST(Inpainter, LayeredFillsOutOfFrameSmoothlyAndOnlyFillPixels) {
  // A wide band that entered the frame on the right, beside a horizontal colour ramp.
  cv::Mat3b truth(100, 200);
  for (int y = 0; y < truth.rows; ++y)
    for (int x = 0; x < truth.cols; ++x) truth(y, x) = cv::Vec3b(40 + y, 100, 200 - y);
  cv::Mat1b fill(truth.size(), uchar(0)), outside(truth.size(), uchar(0));
  fill(cv::Rect(120, 0, 80, 100)).setTo(1);
  fill(cv::Rect(120, 0, 80, 100)).copyTo(outside(cv::Rect(120, 0, 80, 100)));
  cv::Mat3b input = truth.clone();
  input.setTo(cv::Scalar(0, 0, 255), fill);
  const cv::Mat1f depth(truth.size(), 4.f);
  const cv::Mat3b out = MakeInpainter("layered")->FillRegions({input, fill, depth, outside});
  cv::Mat diff;
  cv::absdiff(out, input, diff);
  cv::Mat1b changed;
  cv::cvtColor(diff, changed, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(cv::countNonZero(changed & (fill == 0)), 0);
  // Far from the frame's pixels the fill continues the rows (each row keeps its colour), smoothly.
  double worst = 0, step = 0;
  for (int y = 5; y < 95; ++y)
    for (int x = 121; x < 200; ++x) {
      worst = std::max(worst, cv::norm(cv::Vec3d(out(y, x)) - cv::Vec3d(truth(y, x))));
      step = std::max(step, cv::norm(cv::Vec3d(out(y, x)) - cv::Vec3d(out(y, x - 1))));
    }
  EXPECT_LT(worst, 30) << "largest colour error";
  EXPECT_LT(step, 8) << "largest jump between neighbours (blocky or streaky fills jump)";
}

TEST(Inpainter, LayeredOptionsParseAndCheck) {
  const LayeredFillOptions o = LayeredFillOptions::Parse("layered:r=3;b0=4;b1=20;ons=0");
  EXPECT_EQ(o.telea_radius, 3);
  EXPECT_EQ(o.blend_begin, 4);
  EXPECT_EQ(o.blend_end, 20);
  EXPECT_FALSE(o.outside_ns);
  EXPECT_THROW(LayeredFillOptions::Parse("layered:b0=9;b1=2"), Error);
  EXPECT_THROW(LayeredFillOptions::Parse("layered:zz=1"), Error);
  EXPECT_THROW(MakeInpainter("nonsense"), Error);
}

// A 120x120 fill in a grey (100) image, vacated by a moving object (now at the right, its pixels
// no sources), holds one lone rendered speck of white (a pixel of the object its mask missed) and
// a 2x2 block of blue (each of its pixels has 3 rendered neighbours): the smooth filler takes no
// colour from the speck, and from the block only while 3 neighbours are enough (sn=3, the
// default; not sn=4); with every rendered pixel a source (sn=0) or without moving objects the
// speck's Voronoi cell is white.
TEST(Inpainter, SmoothFillTakesNoColourFromALoneSpeckBesideWhatAnObjectVacated) {
  cv::Mat3b image(160, 160, cv::Vec3b(100, 100, 100));
  cv::Mat1b fill(160, 160, uchar(0)), object(160, 160, uchar(0));
  fill(cv::Rect(20, 20, 120, 120)).setTo(255);
  object(cv::Rect(140, 20, 20, 120)).setTo(255);
  image(cv::Rect(140, 20, 20, 120)).setTo(cv::Vec3b(0, 0, 0));
  fill(60, 60) = 0;
  image(60, 60) = cv::Vec3b(255, 255, 255);
  fill(cv::Rect(100, 100, 2, 2)).setTo(0);
  image(cv::Rect(100, 100, 2, 2)).setTo(cv::Vec3b(255, 0, 0));
  const cv::Mat1f depth(160, 160, 1.f);
  const cv::Mat1b none;
  const auto fill_with = [&](int sn, bool moving) {
    SmoothFillOptions o;
    o.min_source_neighbours = sn;
    return SmoothFill({image, fill, depth, none, &object, moving}, o);
  };
  const cv::Mat3b out = fill_with(3, true);
  // Red tells the white speck's colour (grey and blue have little).
  EXPECT_LT(out(62, 62)[2], 105) << "the speck coloured the fill";
  EXPECT_EQ(out(60, 60), cv::Vec3b(255, 255, 255)) << "the speck itself stays";
  EXPECT_GT(out(103, 103)[0], 150) << "the block (3 neighbours each) is a source with sn=3";
  EXPECT_LT(fill_with(4, true)(103, 103)[0], 110) << "and not with sn=4";
  EXPECT_GT(fill_with(0, true)(62, 62)[2], 150) << "with every rendered pixel a source, the speck's cell is white";
  EXPECT_GT(fill_with(3, false)(62, 62)[2], 150) << "and so it is without moving objects";
  // Where no source has enough neighbours, the rule gives way (the lone pixels, not the objects'):
  // a fill whose only rendered pixels are the speck and the object's.
  cv::Mat1b all = fill.clone();
  all(cv::Rect(0, 0, 160, 20)).setTo(255);
  all(cv::Rect(0, 140, 160, 20)).setTo(255);
  all(cv::Rect(0, 0, 20, 160)).setTo(255);
  all(cv::Rect(100, 100, 2, 2)).setTo(255);
  SmoothFillOptions strict;
  strict.min_source_neighbours = 8;
  const cv::Mat3b only = SmoothFill({image, all, depth, none, &object, true}, strict);
  EXPECT_GT(only(62, 62)[2], 150) << "the speck, the only source that is not the object's";
  EXPECT_GT(only(80, 135)[2], 150) << "even next to the object, whose pixels stay no sources";
  EXPECT_THROW(MakeInpainter("smooth:sn=9"), Error);
  EXPECT_THROW(MakeInpainter("smooth:sn=2.5"), Error);
  EXPECT_THROW(MakeInpainter("smooth:sr=1.5"), Error);
  EXPECT_THROW(MakeInpainter("smooth:s=2x"), Error);
  EXPECT_NO_THROW(MakeInpainter("smooth:s=2.5;sr=3"));
  EXPECT_NO_THROW(MakeInpainter("smooth:sn=0"));
}

}  // namespace
}  // namespace fa
