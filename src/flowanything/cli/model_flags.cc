#include "flowanything/cli/model_flags.h"

#include "flowanything/models/network_models.h"
#include "flowanything/util/error.h"

namespace fa {
void AddModelFlags(CLI::App* g, ModelSpec* f) {
  g->add_option("--depth-model", f->depth_model,
                "Depth network for photos without a depth file: .onnx (OpenCV dnn) or TorchScript .pt (docs/models.md)");
  g->add_option("--depth-model-kind", f->depth_model_kind,
                "What the depth network expects and outputs: " + DepthPresetNames() + " (NAME@WxH: a fixed input size)");
  g->add_option("--seg-model", f->seg_model,
                "Instance segmentation TorchScript model for --objects without masks: returns (masks, scores) or a label image");
  g->add_option("--seg-model-kind", f->seg_model_kind, "Its input convention: " + SegPresetNames());
  g->add_option("--seg-score", f->seg_score, "Smallest score of a kept mask")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  g->add_option("--seg-min-area", f->seg_min_area, "Smallest kept instance as a share of the image")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  g->add_option("--inpaint-model", f->inpaint_model,
                "Inpainting TorchScript model (LaMa big-lama.pt convention); replaces --inpaint");
  g->add_option("--mpi-model", f->mpi_model,
                "Network MPI TorchScript model (AdaMPI-style: image, disparity, planes -> colour, density); replaces the built-in MPI");
  g->add_option("--model-threads", f->model_threads, "Threads for model inference (0 = the run's --threads)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

}  // namespace fa
