#include "flowanything/generator/scene_loader.h"

#include <cmath>

#include "flowanything/io/image_io.h"
#include "flowanything/scene/demo_scene.h"
#include "flowanything/scene/segments.h"
#include "flowanything/util/error.h"
#include "flowanything/util/format.h"

namespace fa {

void SceneInputs::Check() const {
  if (DepthKindName(depth_kind)[0] == '?') throw OptionError("depth_kind", ": not a known kind");
  if (!(std::isfinite(depth_scale) && depth_scale > 0))
    throw OptionError("depth_scale", ": must be finite and > 0, got " + FormatNumber(depth_scale));
  if (intrinsics) CheckIntrinsics(*intrinsics, "intrinsics");
  if (!(std::isfinite(fov_deg) && fov_deg > 0 && fov_deg < 180))
    throw OptionError("fov", ": must be a finite angle in degrees with 0 < fov < 180, got " + FormatNumber(fov_deg));
  if (!(std::isfinite(max_megapixels) && max_megapixels >= 0 && max_megapixels <= 1e4))
    throw OptionError("max_megapixels", ": must be in 0..10000 (0: no limit), got " + FormatNumber(max_megapixels));
}

LoadedScene LoadScene(const SceneFiles& files, const SceneInputs& in, const GeneratorOptions& o, const ModelSet& models) {
  in.Check();
  LoadedScene out;
  out.image_path = files.image;
  out.stem = files.stem;
  out.planes = o.planes;
  std::string note;
  auto png = std::make_shared<std::vector<unsigned char>>();
  cv::Mat3b image = ReadPhoto(files.image, &note, png.get(), in.max_megapixels);
  if (!note.empty()) out.notes.push_back(note);
  SceneDepth depth;
  if (!files.depth.empty()) {
    const cv::Mat1f raw = ReadDepthFile(files.depth, in.depth_kind);
    if (raw.size() != image.size())
      throw FileError(files.depth, "depth is " + std::to_string(raw.cols) + "x" + std::to_string(raw.rows) +
                                       " but the image " + files.image + " is " + std::to_string(image.cols) + "x" +
                                       std::to_string(image.rows));
    depth = MakeSceneDepth(raw, in.depth_kind, in.depth_scale, files.depth);
    out.depth_source = files.depth;
    out.depth_kind = DepthKindName(in.depth_kind);
  } else if (models.depth) {
    depth = models.depth->Estimate(image, files.image);
    out.depth_source = "model:" + models.depth->Name();
    out.depth_kind = depth.metric ? "depth" : "inverse";
  } else {
    throw FileError(files.image, "no depth file and no depth model");
  }
  const Intrinsics k = in.intrinsics ? *in.intrinsics : Intrinsics::FromHorizontalFov(image.cols, image.rows, in.fov_deg);
  cv::Mat1i instances;
  if (o.objects.pick.max_objects > 0) {
    if (!files.mask.empty()) {
      instances = ReadInstanceMask(files.mask, image.size());
    } else if (models.segments) {
      instances = models.segments->Segment(image, files.image);
    }
  }
  out.scene = std::make_unique<ImageScene>(std::move(image), std::move(depth), k, o, instances);
  out.img1_png = std::move(png);
  return out;
}

LoadedScene LoadDemoScene(const GeneratorOptions& o) {
  DemoScene demo = MakeDemoScene();
  SceneDepth depth = MakeSceneDepth(demo.depth, DepthKind::kDepth, 1.0, "built-in demo scene");
  LoadedScene out;
  out.image_path = out.depth_source = "builtin:demo";
  out.stem = "demo";
  out.depth_kind = "depth";
  out.planes = o.planes;
  out.scene = std::make_unique<ImageScene>(demo.image, std::move(depth), demo.intrinsics, o, demo.instances);
  return out;
}

}  // namespace fa
