#pragma once
// The generative inpainting pass (`flowanything inpaint DATASET`, docs/realism.md): refines the
// filled pixels (hole.png) of every img2 of an existing dataset in place, with a network
// inpainter or an external command, sample by sample, in any layout (the manifest names the
// files; webdataset members are read in place). Only fill-mask pixels ever change. Each sample is
// written to a temporary file and renamed over img2.png, then its id is appended to
// DATASET/inpaint-done.txt, so a killed pass continues where it stopped; in a webdataset the
// refined img2 members of one tar go in by one rewrite of that tar (TAR.partial renamed over it),
// and only then are its samples' ids appended. The inpainter sees img2
// with the fill pixels zeroed (the LaMa and Stable Diffusion convention), so a sample redone after
// a kill gives the same result as an uninterrupted pass.
#include <memory>
#include <string>

#include "flowanything/inpaint/inpainter.h"

namespace fa {

struct RefinePassOptions {
  // External command, run through /bin/sh: 'CMD {image} {mask} {out}' once per sample, or with
  // '{list}' once per batch of `batch` samples; {list} names a text file of lines "IMAGE MASK OUT"
  // (tab-separated). The mask is 255 where to fill. Empty: use `model`.
  std::string command;
  int batch = 8;                             // samples per run of a {list} command
  std::shared_ptr<const Inpainter> model;    // a network inpainter (--inpaint-model), if no command
  std::string exchange_ext = "png";          // image files handed to the command: png | ppm (mask .pgm)
  long limit = -1;                           // stop after this many refined samples (-1: all)
  bool quiet = false;
  void Check() const;                        // throws OptionError naming the field
};

struct RefineSummary {
  long refined = 0;  // samples refined by this run
  long skipped = 0;  // already refined by an earlier run (inpaint-done.txt)
  long empty = 0;    // samples with no fill pixel
};

// Throws fa::Error naming the file or the sample on bad input or a failing command; what was
// finished before stays recorded.
RefineSummary RefineDataset(const std::string& dataset, const RefinePassOptions& options);

// The record of refined samples in a dataset folder.
std::string RefineRecordPath(const std::string& dataset);

}  // namespace fa
