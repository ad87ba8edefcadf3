#pragma once
// Parsing of comma-separated numeric flags shared by subcommands; errors name the flag.
#include <string>
#include <utility>
#include <vector>

#include "flowanything/geometry/intrinsics.h"
#include "flowanything/geometry/rigid3.h"

namespace fa {

// "1,2.5,-3" -> {1, 2.5, -3}; every item a number (callers check finiteness and ranges).
std::vector<double> ParseNumberList(const std::string& text, const std::string& flag);
// tx,ty,tz,ax,ay,az (radians, R = Rz Ry Rx) or 12 numbers (R row-major, then t); finite,
// |t| <= 1e6, |angle| <= 2 pi, R a rotation.
Rigid3 ParseRigidMotion(const std::string& text, const std::string& flag);
// "H,W" -> {H, W}: two whole numbers (callers check ranges).
std::pair<int, int> ParseSizePair(const std::string& text, const std::string& flag);
// fx,fy,cx,cy, all finite, with fx, fy > 0.
Intrinsics ParseIntrinsicsText(const std::string& text, const std::string& flag);

}  // namespace fa
