#pragma once
// Optional parts of the program that pull in heavy libraries (LibTorch; OpenCV's GDAL-linked image
// codecs) live in shared libraries opened on first use, so commands that never need them start in
// milliseconds. A plugin exports one C function returning a pointer to its API table.
#include <string>

namespace fa {

// Opens plugin `file` (e.g. "libflowanything_torch.so") and returns the address of `symbol`, or
// nullptr with *why set. Looked up in order: the folder named by environment variable `env_dir`
// (if set), the executable's own folder, its ../lib/flowanything, and the build folder the
// program was compiled in. Each plugin is opened at most once per process.
void* OpenPluginSymbol(const std::string& file, const std::string& symbol, const char* env_dir, std::string* why);

// A plugin's API table: `symbol` is `extern "C" const Api* symbol()` and Api's first member is
// `int version`. Returns nullptr with *why set when the plugin or symbol is missing or the table is
// of another version (a plugin left from another build).
template <typename Api>
const Api* OpenPluginTable(const std::string& file, const std::string& symbol, int version, std::string* why) {
  std::string reason;
  using Entry = const Api* (*)();
  auto entry = reinterpret_cast<Entry>(OpenPluginSymbol(file, symbol, "FLOWANYTHING_PLUGIN_DIR", &reason));
  const Api* api = entry ? entry() : nullptr;
  if (api && api->version != version) {
    reason = file + " is of another FlowAnything version (rebuild it)";
    api = nullptr;
  }
  if (!api && why) *why = reason;
  return api;
}

// A table of the LibTorch plugin (torch/plugin.cc exports them; their doors are
// models/torch_plugin.h, estimation/flow_network.h and train/run_training.h). When it cannot be
// opened, *why says so and how to build with LibTorch.
inline constexpr const char* kTorchPluginFile = "libflowanything_torch.so";
template <typename Api>
const Api* OpenTorchPluginTable(const std::string& symbol, int version, std::string* why) {
  std::string reason;
  const Api* api = OpenPluginTable<Api>(kTorchPluginFile, symbol, version, &reason);
  if (!api && why)
    *why = "LibTorch is not available: " + reason +
           " (build with LibTorch: Debian package libtorch-dev, cmake -DFLOWANYTHING_WITH_TORCH=ON)";
  return api;
}

}  // namespace fa
