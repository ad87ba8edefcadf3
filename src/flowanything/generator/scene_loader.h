#pragma once
// One input photo (with its depth file, or depth from a model, and an optional instance mask) ->
// an ImageScene ready for pairs, with what the manifest says about it. The built-in demo scene
// likewise. Used by `generate` (through the runner's SceneLoader) and `bench`.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "flowanything/depth/scene_depth.h"
#include "flowanything/generator/pair_generator.h"
#include "flowanything/geometry/intrinsics.h"
#include "flowanything/models/model_set.h"

namespace fa {

// One image loaded and ready: the scene (MPIs built) and what the manifest says about it.
struct LoadedScene {
  std::string image_path;    // the photo, or "builtin:demo"
  std::string depth_source;  // the depth file, "model:NAME", or "builtin:demo"
  std::string stem;          // sample ids derive from it
  std::string depth_kind;    // what the depth was: depth | disparity | inverse
  int planes = 64;
  std::unique_ptr<ImageScene> scene;
  std::shared_ptr<const std::vector<unsigned char>> img1_png;  // the photo's PNG bytes, if reusable
  std::vector<std::string> notes;  // for the user: how the photo was read (e.g. 16-bit or grey converted)
};

// The files of one input ("" = none).
struct SceneFiles {
  std::string image, depth, mask, stem;
};

// How inputs are read: what depth files hold and the camera.
struct SceneInputs {
  DepthKind depth_kind = DepthKind::kInverse;  // what depth files hold
  double depth_scale = 1.0;                    // file value times this = depth or disparity
  std::optional<Intrinsics> intrinsics;        // else from fov_deg, centred
  double fov_deg = kDefaultFovDeg;             // horizontal field of view without intrinsics
  double max_megapixels = 40;                  // larger photos are refused (0: no limit)
  // Throws fa::OptionError naming the field (depth_kind, depth_scale, intrinsics, fov, max_megapixels).
  void Check() const;
};

// Reads the photo, its depth (the file, else models.depth) and, with objects, its instances (the
// mask file, else models.segments), and builds the scene. Throws fa::Error naming the file.
LoadedScene LoadScene(const SceneFiles& files, const SceneInputs& inputs, const GeneratorOptions& options,
                      const ModelSet& models);

// The built-in RGB-D demo scene (scene/demo_scene.h) as an input.
LoadedScene LoadDemoScene(const GeneratorOptions& options);

}  // namespace fa
