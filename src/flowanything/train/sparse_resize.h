#pragma once
// SparseFlowAugmentor.resize_sparse_flow_map (RAFT core/utils/augmentor.py): the valid points of a
// sparse flow field moved to the rounded scaled positions of a W' x H' grid, W' = round(W fx),
// H' = round(H fy). Only points with 0 < x' < W' and 0 < y' < H' are kept (strict, so row and
// column 0 stay empty, as in the official code); a later point overwrites an earlier one at the
// same position (row-major order, as numpy's fancy assignment). Rounding is half to even (numpy).
#include <opencv2/core.hpp>

namespace fa::train {

void ResizeSparseFlowMap(const cv::Mat2f& flow, const cv::Mat1f& valid, double fx, double fy, cv::Mat2f* flow_out,
                         cv::Mat1f* valid_out);

}  // namespace fa::train
