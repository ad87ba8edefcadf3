// The flow networks (fa_nets: RAFT, SEA-RAFT) behind the plugin's torch-free FlowNetwork
// interface (estimation/flow_network.h).
#include <cstring>

#include <opencv2/imgproc.hpp>

#include "flowanything/torch/nets_flow_network.h"
#include "flowanything/nets/flow_estimator.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

class NetsFlowNetwork : public FlowNetwork {
 public:
  explicit NetsFlowNetwork(const FlowNetworkOptions& o) {
    try {
      estimator_ = std::make_unique<nets::FlowEstimator>(o);
    } catch (const Error&) {
      throw;
    } catch (const std::exception& ex) {
      throw Error(FirstLine(ex.what(), 2000));
    }
  }

  void Estimate(const cv::Mat3b& img1, const cv::Mat3b& img2, cv::Mat2f* flow, cv::Mat4f* info) const override {
    cv::Mat3b rgb1, rgb2;
    cv::cvtColor(img1, rgb1, cv::COLOR_BGR2RGB);
    cv::cvtColor(img2, rgb2, cv::COLOR_BGR2RGB);
    nets::FlowField f;
    try {
      f = estimator_->Estimate({rgb1.data, rgb1.cols, rgb1.rows, rgb1.step}, {rgb2.data, rgb2.cols, rgb2.rows, rgb2.step});
    } catch (const std::exception& ex) {
      throw Error(estimator_->model_name() + ": " + FirstLine(ex.what(), 2000));
    }
    *flow = cv::Mat2f(f.height, f.width);
    std::memcpy(flow->data, f.flow.data(), f.flow.size() * sizeof(float));
    if (!f.info.empty()) {
      *info = cv::Mat4f(f.height, f.width);
      std::memcpy(info->data, f.info.data(), f.info.size() * sizeof(float));
    } else {
      info->release();
    }
  }
  std::string name() const override { return estimator_->model_name(); }

 private:
  std::unique_ptr<nets::FlowEstimator> estimator_;
};

}  // namespace

std::unique_ptr<FlowNetwork> MakeNetsFlowNetwork(const FlowNetworkOptions& options) {
  return std::make_unique<NetsFlowNetwork>(options);
}

}  // namespace fa
