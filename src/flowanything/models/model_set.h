#pragma once
// The models a generate run uses (depth, instance segmentation, inpainting, network MPI), named by
// a ModelSpec and loaded once at start-up, so that a bad model file fails before any sample is
// written. Torch-free; TorchScript models open the LibTorch plugin.
#include <memory>
#include <string>

#include "flowanything/inpaint/inpainter.h"
#include "flowanything/models/providers.h"

namespace fa {

// Model files and their settings ("" = none). Error messages name these fields.
struct ModelSpec {
  std::string depth_model;            // .onnx / .pt depth network for photos without a depth file
  std::string depth_model_kind;       // its preset (DepthPresetNames); required with depth_model
  std::string seg_model;              // instance segmentation TorchScript model
  std::string seg_model_kind;         // its preset (SegPresetNames); required with seg_model
  double seg_score = 0.5;   // smallest score of a kept mask, in [0, 1]
  double seg_min_area = 0.005;        // smallest kept instance as a share of the image, in [0, 1]
  std::string inpaint_model;          // inpainting TorchScript model (LaMa convention)
  std::string mpi_model;              // network MPI TorchScript model (AdaMPI style)
  int model_threads = 0;              // inference threads; 0: the run's

  // Ranges and pairings (a kind needs its model); throws fa::OptionError naming the field.
  void Check() const;
};

struct ModelSet {
  std::shared_ptr<const DepthProvider> depth;        // used when an image has no depth file
  bool depth_is_prior = false;                       // `depth` is the weight-free geometric prior
  std::shared_ptr<const InstanceProvider> segments;  // used when an image has no mask file
  std::shared_ptr<const Inpainter> inpainter;        // replaces the generator's filler when set
  std::shared_ptr<const MpiProvider> mpi;            // replaces the built-in MPI when set
};

// Loads what `spec` names and runs each model once on a small input; throws fa::OptionError naming
// the field and the model file. Without a depth model, `depth` is the weight-free geometric prior.
ModelSet LoadModels(const ModelSpec& spec, int threads);

}  // namespace fa
