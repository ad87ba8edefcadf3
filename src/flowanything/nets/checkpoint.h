// Checkpoint files: our own readers and writers for
//  - `.pth` as torch >= 1.6 writes it (zip of data.pkl + data/<key> + version): OrderedDict state
//    dicts as saved by `torch.save(model.state_dict())`, with or without `module.` prefixes;
//  - `.safetensors` (F64/F32/F16/BF16/I64/I32/I16/I8/U8/BOOL), with the `__metadata__` alias map
//    written by safetensors' `save_model` (HF PyTorchModelHubMixin) restored on reading.
// LibTorch 1.13's `torch::pickle_load` cannot read OrderedDict state dicts, hence this code.
//
// All failures throw CheckpointError (a std::runtime_error) whose message names the file.
#pragma once

#include <torch/nn/module.h>
#include <torch/types.h>

#include <string>
#include <utility>
#include <vector>

#include "flowanything/nets/zip.h"  // CheckpointError

namespace fa::nets {

// An ordered state dict. Names that alias each other (e.g. RAFT `norm3` / `downsample.1`) hold
// tensors sharing one storage.
struct StateDict {
  std::vector<std::pair<std::string, torch::Tensor>> entries;
  // `.pth` only: the `_metadata` attribute, (module prefix, version) in file order. Optional when
  // writing (torch.load and load_state_dict accept files without it).
  std::vector<std::pair<std::string, int64_t>> metadata;

  // nullptr if absent.
  const torch::Tensor* Find(const std::string& name) const;
};

// Detects the format from the content (zip -> .pth, else safetensors header), not the extension.
StateDict ReadCheckpoint(const std::string& path);
StateDict ReadPth(const std::string& path);
StateDict ReadSafetensors(const std::string& path);

// Writes the torch 1.13 `torch.save` layout: zip records `<stem>/data.pkl`, `<stem>/data/<k>` (in
// lexicographic order of k), `<stem>/version`, where <stem> is the file name without its
// extension. Tensors sharing storage are stored once. Readable by Python `torch.load`.
void WritePth(const StateDict& state, const std::string& path);
// Serialises like WritePth into memory; `stem` is the zip folder name.
std::vector<uint8_t> PthBytes(const StateDict& state, const std::string& stem);

// Writes the layout of safetensors' `save_model`: of each group of names that alias the same
// tensor only the name sorting first is kept; `__metadata__` maps each removed name to it. Tensors
// are ordered by dtype (widest first, as safetensors sorts), then name.
void WriteSafetensors(const StateDict& state, const std::string& path);

// The state dict of a module in PyTorch's order (pre-order over modules; in each module its own
// parameters, then its buffers). A submodule registered under two names appears under both.
// Tensors are the module's own (not copies). `metadata` gets one entry per module
// (version 2 for BatchNorm/InstanceNorm modules, 1 otherwise, as PyTorch writes it).
StateDict ModuleStateDict(const torch::nn::Module& module);

// Copies `state` into the module's parameters and buffers (under NoGradGuard). A leading
// "module." (DataParallel) is stripped from file names; names aliasing each other count as one.
// Strict: any missing key, unexpected key or shape mismatch gives one CheckpointError that names
// `path` and lists every offending key (with expected and found shapes). Values are cast to the
// model's dtype.
void LoadStateDict(torch::nn::Module& module, const StateDict& state, const std::string& path);

}  // namespace fa::nets
