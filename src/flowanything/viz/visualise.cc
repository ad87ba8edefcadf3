#include "flowanything/viz/visualise.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "flowanything/viz/colour_wheel.h"
#include "flowanything/eval/metrics.h"
#include "flowanything/util/check.h"

namespace fa {

cv::Mat3b FlowErrorColour(const cv::Mat2f& pred, const cv::Mat2f& gt, const cv::Mat1b& valid, const cv::Mat1b& occ) {
  FA_CHECK(pred.size() == gt.size() && valid.size() == gt.size() && (occ.empty() || occ.size() == gt.size()));
  cv::Mat3b out(gt.size(), cv::Vec3b(0, 0, 0));
  for (int y = 0; y < gt.rows; ++y)
    for (int x = 0; x < gt.cols; ++x) {
      if (!valid(y, x)) continue;
      const double e = EndPointError(pred(y, x), gt(y, x));
      const double mag = std::hypot(static_cast<double>(gt(y, x)[0]), static_cast<double>(gt(y, x)[1]));
      const double n = std::min(e / 3.0, mag > 0 ? 20.0 * e / mag : (e > 0 ? 1e9 : 0.0));
      const ErrorColourStep* step = &kKittiErrorColours[9];
      for (const ErrorColourStep& s : kKittiErrorColours)
        if (n >= s.lo && n < s.hi) {
          step = &s;
          break;
        }
      cv::Vec3b c(step->b, step->g, step->r);
      if (!occ.empty() && occ(y, x)) c = cv::Vec3b(c[0] / 2, c[1] / 2, c[2] / 2);
      out(y, x) = c;
    }
  return out;
}

void LabelTile(cv::Mat3b& tile, const std::string& text) {
  const double scale = std::clamp(tile.cols / 400.0, 0.35, 0.8);
  int base = 0;
  const cv::Size ts = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base);
  cv::rectangle(tile, cv::Rect(0, 0, std::min(tile.cols, ts.width + 8), std::min(tile.rows, ts.height + base + 8)),
                cv::Scalar(30, 30, 30), cv::FILLED);
  cv::putText(tile, text, cv::Point(4, ts.height + 4), cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(255, 255, 255), 1,
              cv::LINE_AA);
}

cv::Mat3b SampleGrid(const cv::Mat3b& img1, const cv::Mat3b& img2, const cv::Mat2f& flow, const cv::Mat1b& valid,
                     const cv::Mat1b& occ, const cv::Mat1b& hole, double max_flow) {
  const cv::Size s = img1.size();
  FA_CHECK(img2.size() == s && flow.size() == s && valid.size() == s && occ.size() == s && hole.size() == s);
  auto mask = [](const cv::Mat1b& m) {
    cv::Mat1b m255 = (m != 0);
    cv::Mat3b c;
    cv::cvtColor(m255, c, cv::COLOR_GRAY2BGR);
    return c;
  };
  cv::Mat3b tiles[6] = {img1.clone(), img2.clone(), FlowToColour(flow, max_flow, valid), mask(valid), mask(occ), mask(hole)};
  const char* names[6] = {"img1", "img2", "flow", "valid", "occ", "hole"};
  for (int i = 0; i < 6; ++i) LabelTile(tiles[i], names[i]);
  cv::Mat3b top, bottom, sheet;
  cv::hconcat(std::vector<cv::Mat>{tiles[0], tiles[1], tiles[2]}, top);
  cv::hconcat(std::vector<cv::Mat>{tiles[3], tiles[4], tiles[5]}, bottom);
  cv::vconcat(top, bottom, sheet);
  return sheet;
}

}  // namespace fa
