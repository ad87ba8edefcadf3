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

}  // namespace fa
