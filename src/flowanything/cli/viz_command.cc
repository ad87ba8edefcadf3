// `flowanything viz`: flow colour pictures, error maps and sample sheets.
#include <cmath>
#include <iostream>
#include <memory>

#include "flowanything/cli/commands.h"
#include "flowanything/viz/colour_wheel.h"
#include "flowanything/dataset/dataset_reader.h"
#include "flowanything/viz/visualise.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/image_io.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

struct VizArgs {
  std::string flow, pred, gt, valid, occ, sample, dataset, id, out;
  double max_flow = 0;
};

int RunViz(const VizArgs& a) {
  const int modes = !a.flow.empty() + (!a.pred.empty() || !a.gt.empty()) + (!a.sample.empty() || !a.dataset.empty());
  if (modes != 1)
    throw Error("viz: give exactly one of FLOW (colour), --pred with --gt (error map), or --sample / --dataset with --id (sheet)");
  if (!(std::isfinite(a.max_flow) && a.max_flow >= 0 && a.max_flow <= 1e9))
    throw Error("--max-flow: must be finite, in 0..1e9 px (0 = the image's largest |F|)");
  cv::Mat3b picture;
  if (!a.flow.empty()) {
    FlowField f = ReadFlowFile(a.flow);
    if (!a.valid.empty()) {
      const cv::Mat1b v = ReadMaskFile(a.valid);
      if (v.size() != f.flow.size()) throw FileError(a.valid, "mask size differs from the flow " + a.flow);
      f.valid &= v;
    }
    picture = FlowToColour(f.flow, a.max_flow, f.valid);
  } else if (!a.pred.empty() || !a.gt.empty()) {
    if (a.pred.empty() || a.gt.empty()) throw Error("--pred and --gt go together");
    const FlowField pred = ReadFlowFile(a.pred), gt = ReadFlowFile(a.gt);
    if (pred.flow.size() != gt.flow.size()) throw FileError(a.pred, "prediction size differs from the ground truth " + a.gt);
    cv::Mat1b valid = gt.valid & pred.valid;
    if (!a.valid.empty()) {
      const cv::Mat1b v = ReadMaskFile(a.valid);
      if (v.size() != gt.flow.size()) throw FileError(a.valid, "mask size differs from the ground truth " + a.gt);
      valid &= v;
    }
    cv::Mat1b occ;
    if (!a.occ.empty()) {
      occ = ReadMaskFile(a.occ);
      if (occ.size() != gt.flow.size()) throw FileError(a.occ, "mask size differs from the ground truth " + a.gt);
    }
    picture = FlowErrorColour(pred.flow, gt.flow, valid, occ);
  } else {
    LoadedSample s;
    if (!a.sample.empty()) {
      s = LoadSampleFolder(a.sample);
    } else {
      if (a.id.empty()) throw Error("--dataset needs --id (a sample id from its manifest.jsonl)");
      const std::vector<ManifestLine> lines = ReadManifest(a.dataset);
      const ManifestLine* line = nullptr;
      for (const ManifestLine& l : lines)
        if (l.id == a.id) line = &l;
      if (!line) throw FileError(a.dataset + "/manifest.jsonl", "no sample with id '" + a.id + "'");
      s = LoadSample(a.dataset, *line);
    }
    picture = SampleGrid(s.img1, s.img2, s.flow, s.valid, s.occ, s.hole, a.max_flow);
  }
  WritePng(a.out, picture);
  return 0;
}

}  // namespace

std::function<int()> AddVizCommand(CLI::App& app) {
  auto args = std::make_shared<VizArgs>();
  VizArgs& a = *args;
  CLI::App* c = app.add_subcommand(
      "viz",
      "Pictures of flow: FLOW -> Middlebury colour wheel (unknown black); --pred P --gt G -> KITTI error colours;\n"
      "--sample DIR or --dataset DIR --id ID -> one sheet of img1, img2, flow colour, valid, occ, hole");
  c->add_option("flow", a.flow, "Flow file to colour (.flo .png .pfm .npy .flo5)");
  c->add_option("--max-flow", a.max_flow, "Colour-wheel radius in pixels (0 = the image's largest known |F|)")->capture_default_str();
  c->add_option("--pred", a.pred, "Predicted flow, for an error map");
  c->add_option("--gt", a.gt, "Ground-truth flow, for an error map");
  c->add_option("--valid", a.valid, "Mask: only where non-zero");
  c->add_option("--occ", a.occ, "Error map: occlusion mask (occluded pixels drawn at half brightness)");
  c->add_option("--sample", a.sample, "A generated sample folder (img1.png, img2.png, flow.flo, valid/occ/hole.png)");
  c->add_option("--dataset", a.dataset, "A generated dataset folder (with manifest.jsonl); use with --id");
  c->add_option("--id", a.id, "Sample id in the dataset's manifest");
  c->add_option("--out", a.out, "Output PNG")->required();
  return [args] { return RunViz(*args); };
}

}  // namespace fa
