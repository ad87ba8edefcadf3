// RAFT's separable ConvGRU (update.SepConvGRU): a 1x5 (horizontal) pass, then a 5x1 (vertical)
// pass, with the official parameter names (convz1 ... convq2). RAFT (full) and FlowFormer++'s GMA
// update block both use it.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/conv.h>
#include <torch/types.h>

#include "flowanything/nets/layers.h"

namespace fa::nets {

struct SepConvGRU : torch::nn::Module {
  Conv2d convz1{nullptr}, convr1{nullptr}, convq1{nullptr};
  Conv2d convz2{nullptr}, convr2{nullptr}, convq2{nullptr};
  SepConvGRU(int64_t hidden, int64_t input) {
    const int64_t c = hidden + input;
    auto conv = [&](const char* name, std::vector<int64_t> k, std::vector<int64_t> pad) {
      return register_module(name, Conv2d(torch::nn::Conv2dOptions(c, hidden, k).padding(pad)));
    };
    convz1 = conv("convz1", {1, 5}, {0, 2});
    convr1 = conv("convr1", {1, 5}, {0, 2});
    convq1 = conv("convq1", {1, 5}, {0, 2});
    convz2 = conv("convz2", {5, 1}, {2, 0});
    convr2 = conv("convr2", {5, 1}, {2, 0});
    convq2 = conv("convq2", {5, 1}, {2, 0});
  }
  static torch::Tensor Step(Conv2d& cz, Conv2d& cr, Conv2d& cq, ConvPair& zr, const torch::Tensor& h,
                            const torch::Tensor& x) {
    const torch::Tensor hx = torch::cat({h, x}, 1);
    const auto [z_in, r_in] = zr(*cz, *cr, hx);  // the gates' convolutions share their input
    const torch::Tensor z = torch::sigmoid(z_in);
    const torch::Tensor r = torch::sigmoid(r_in);
    const torch::Tensor q = torch::tanh(cq->forward(torch::cat({r * h, x}, 1)));
    return (1 - z) * h + z * q;
  }
  torch::Tensor forward(const torch::Tensor& h, const torch::Tensor& x) {
    return Step(convz2, convr2, convq2, zr2_, Step(convz1, convr1, convq1, zr1_, h, x), x);
  }

 private:
  ConvPair zr1_, zr2_;
};

}  // namespace fa::nets
