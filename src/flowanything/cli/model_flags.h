#pragma once
// The generate command's model flags (--depth-model, --seg-model, --inpaint-model, --mpi-model and
// their kinds) and the models they load. Models are loaded once at start-up, so a bad model file
// fails before any sample is written.
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "flowanything/inpaint/inpainter.h"
#include "flowanything/models/providers.h"

namespace fa {

struct ModelFlags {
  std::string depth_model, depth_model_kind;
  std::string seg_model, seg_model_kind;
  double seg_score_threshold = 0.5;
  double seg_min_area = 0.005;
  std::string inpaint_model;
  std::string mpi_model;
  int model_threads = 0;  // 0: the run's thread count
};

struct Models {
  std::shared_ptr<const DepthProvider> depth;        // used when an image has no depth file
  std::shared_ptr<const InstanceProvider> segments;  // used when an image has no mask file
  std::shared_ptr<const Inpainter> inpainter;        // replaces --inpaint when set
  std::shared_ptr<const MpiProvider> mpi;            // replaces the built-in MPI when set
};

void AddModelFlags(CLI::App* generate, ModelFlags* flags);
// Loads what the flags name and checks each model on a small input; throws fa::Error naming the
// model file. With no depth model, `depth` is the weight-free geometric prior.
Models LoadModels(const ModelFlags& flags, int threads);

}  // namespace fa
