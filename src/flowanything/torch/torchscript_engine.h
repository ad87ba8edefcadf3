#pragma once
// The plugin's TorchScript engine (the door: models/torch_plugin.h; exported by torch/plugin.cc).
#include <memory>
#include <string>

#include "flowanything/models/inference_engine.h"

namespace fa {

// Loads a TorchScript module for inference on `threads` threads; throws fa::FileError naming it.
std::unique_ptr<InferenceEngine> LoadTorchScript(const std::string& path, int threads);
// Compiles TorchScript `source` into a module file (for tests); throws fa::FileError naming it.
void SaveTorchScript(const std::string& source, const std::string& path);

}  // namespace fa
