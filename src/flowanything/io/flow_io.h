#pragma once
// Flow and depth file formats of DESIGN.md section 7: Middlebury .flo, KITTI 16-bit PNG, PFM.
// Flow fields are CV_32FC2 (u, v) in pixels; masks CV_8UC1 with 0 / 1.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace fa {

// Middlebury .flo: tag 202021.25, int32 width, int32 height, then (u, v) float32 row-major, little
// endian. Where `valid` is given and 0, the file holds the "unknown" value 1e10.
void WriteFlo(const std::string& path, const cv::Mat2f& flow, const cv::Mat1b& valid = cv::Mat1b());
std::vector<unsigned char> EncodeFlo(const cv::Mat2f& flow, const cv::Mat1b& valid = cv::Mat1b());
// Unknown pixels (|u| or |v| > 1e9) come back unchanged; UnknownFlowMask marks them. The bytes
// decoder is io/flow_formats.h DecodeFlo.
cv::Mat2f ReadFlo(const std::string& path);
cv::Mat1b KnownFlowMask(const cv::Mat2f& flow);
inline constexpr float kUnknownFlow = 1e10f;
inline constexpr float kFloTag = 202021.25f;  // "PIEH"

// KITTI flow PNG: 16-bit RGB with R = u*64 + 2^15, G = v*64 + 2^15, B = valid; values clamped to
// 0..65535, so |flow| is representable up to 512 px at 1/64 px steps.
void WriteKittiFlow(const std::string& path, const cv::Mat2f& flow, const cv::Mat1b& valid);
std::vector<unsigned char> EncodeKittiFlow(const cv::Mat2f& flow, const cv::Mat1b& valid);
// The bytes decoder is io/flow_formats.h DecodeKittiFlow.
void ReadKittiFlow(const std::string& path, cv::Mat2f* flow, cv::Mat1b* valid);

// PFM: "Pf" (1 channel) or "PF" (3 channels), "W H", scale (negative = little endian), rows
// stored bottom to top. Read returns CV_32FC1 or CV_32FC3 in top-to-bottom order.
void WritePfm(const std::string& path, const cv::Mat& image);
std::vector<unsigned char> EncodePfm(const cv::Mat& image);
cv::Mat ReadPfm(const std::string& path);

// Writes a mask (0/1) as an 8-bit PNG with 0 / 255 so it can be looked at.
void WriteMaskPng(const std::string& path, const cv::Mat1b& mask);

}  // namespace fa
