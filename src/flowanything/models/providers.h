#pragma once
// What the generator asks of learned models (or of their weight-free stand-ins). Implementations
// live in models/ and are made from the CLI's model flags; the generator only sees these
// interfaces. Every implementation is safe to call from one thread at a time per instance.
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "flowanything/depth/scene_depth.h"
#include "flowanything/mpi/mpi.h"

namespace fa {

// Depth of a photo when no depth file is given: a monocular network or the geometric prior.
class DepthProvider {
 public:
  virtual ~DepthProvider() = default;
  // image: 8-bit BGR. `source` names the photo in errors.
  virtual SceneDepth Estimate(const cv::Mat3b& image, const std::string& source) const = 0;
  virtual std::string Name() const = 0;
};

// Instance masks of a photo when no mask file is given (0 = background, k = instance k).
class InstanceProvider {
 public:
  virtual ~InstanceProvider() = default;
  virtual cv::Mat1i Segment(const cv::Mat3b& image, const std::string& source) const = 0;
  virtual std::string Name() const = 0;
};

// A network MPI from a photo and its disparity, on the planes given (front to back).
class MpiProvider {
 public:
  virtual ~MpiProvider() = default;
  virtual Mpi Build(const cv::Mat3b& image, const SceneDepth& depth, const std::vector<float>& plane_depths) const = 0;
  virtual std::string Name() const = 0;
};

}  // namespace fa
