#include "flowanything/util/plugin.h"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <vector>

namespace fa {
namespace {

std::string ExecutableDir() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : self.parent_path().string();
}

struct Opened {
  void* handle = nullptr;
  std::string why;
};

}  // namespace

void* OpenPluginSymbol(const std::string& file, const std::string& symbol, const char* env_dir, std::string* why) {
  static std::mutex m;
  static std::map<std::string, Opened> opened;
  std::lock_guard<std::mutex> lock(m);
  auto [it, fresh] = opened.try_emplace(file);
  Opened& o = it->second;
  if (fresh) {
    std::vector<std::string> dirs;
    if (env_dir)
      if (const char* d = std::getenv(env_dir)) dirs.push_back(d);
    const std::string exe = ExecutableDir();
    if (!exe.empty()) {
      dirs.push_back(exe);
      dirs.push_back(exe + "/../lib/flowanything");
    }
#ifdef FLOWANYTHING_PLUGIN_DIR
    dirs.push_back(FLOWANYTHING_PLUGIN_DIR);
#endif
    std::error_code ec;
    for (const std::string& dir : dirs) {
      const std::string path = dir + "/" + file;
      if (!std::filesystem::exists(path, ec)) continue;
      o.handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (o.handle) break;
      const char* err = dlerror();
      o.why = path + ": " + (err ? err : "cannot be opened");
    }
    if (!o.handle && o.why.empty()) o.why = file + " was not found next to the executable (not built?)";
  }
  if (!o.handle) {
    if (why) *why = o.why;
    return nullptr;
  }
  void* sym = dlsym(o.handle, symbol.c_str());
  if (!sym && why) *why = file + ": has no " + symbol;
  return sym;
}

}  // namespace fa
