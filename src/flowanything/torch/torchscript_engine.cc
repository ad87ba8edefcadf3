// TorchScript models through LibTorch (Debian's libtorch-dev 1.13), in the LibTorch plugin
// (models/torch_plugin.h): torch headers are slow to compile and define glog-style CHECK/LOG macros.
#include <dlfcn.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <sstream>

#include <ATen/Parallel.h>
#include <torch/csrc/jit/runtime/graph_executor.h>
#include <torch/script.h>
#include <torch/version.h>

#include "flowanything/models/inference_engine.h"
#include "flowanything/torch/torchscript_engine.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

std::string TorchMessage(const std::exception& e) {
  if (const auto* c10e = dynamic_cast<const c10::Error*>(&e)) return FirstLine(c10e->what_without_backtrace());
  return FirstLine(e.what());
}

// LibTorch starts with one intra-op thread here; the count is process-wide, so every call sets it.
// The inter-op count can only be set once, before any inter-op work.
void SetTorchThreads(int n) {
  if (at::get_num_threads() != n) at::set_num_threads(n);
  static std::once_flag once;
  std::call_once(once, [n] {
    try {
      at::set_num_interop_threads(n);
    } catch (const std::exception&) {
      // already started: keep LibTorch's count
    }
  });
}

// Operators that models may need beyond LibTorch's own, e.g. torchvision's nms and roi_align for
// Mask R-CNN. torchvision's _C library needs no Python, so loading it registers the operators.
// FLOWANYTHING_TORCH_OPS lists libraries (':'-separated); else Debian's python3-torchvision is tried.
bool LoadExtraOperators() {
  static std::mutex m;
  static bool loaded = false, tried = false;
  std::lock_guard<std::mutex> lock(m);
  if (tried) return loaded;
  tried = true;
  std::vector<std::string> candidates;
  if (const char* env = std::getenv("FLOWANYTHING_TORCH_OPS")) {
    std::stringstream ss(env);
    std::string item;
    while (std::getline(ss, item, ':'))
      if (!item.empty()) candidates.push_back(item);
  } else {
    std::error_code ec;
    for (const char* dir : {"/usr/lib/python3/dist-packages/torchvision", "/usr/local/lib/python3/dist-packages/torchvision"}) {
      if (!std::filesystem::is_directory(dir, ec)) continue;
      for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
        const std::string name = entry.path().filename().string();
        if (name.rfind("_C", 0) == 0 && name.find(".so") != std::string::npos) candidates.push_back(entry.path().string());
      }
    }
  }
  for (const std::string& lib : candidates)
    if (dlopen(lib.c_str(), RTLD_NOW | RTLD_GLOBAL)) loaded = true;
  return loaded;
}

void Flatten(const c10::IValue& v, std::vector<at::Tensor>* out) {
  if (v.isTensor()) {
    out->push_back(v.toTensor());
  } else if (v.isTuple()) {
    for (const c10::IValue& e : v.toTupleRef().elements()) Flatten(e, out);
  } else if (v.isList()) {
    for (const c10::IValue& e : v.toListRef()) Flatten(e, out);
  } else if (v.isTensorList()) {
    for (const at::Tensor& t : v.toTensorVector()) out->push_back(t);
  } else if (v.isGenericDict()) {
    for (const auto& kv : v.toGenericDict()) Flatten(kv.value(), out);
  } else if (v.isDouble() || v.isInt() || v.isBool()) {
    out->push_back(torch::tensor(v.isDouble() ? v.toDouble() : v.isInt() ? double(v.toInt()) : double(v.toBool())));
  } else {
    throw std::runtime_error("output of type " + v.tagKind() + " is not a tensor, tuple, list or dict of tensors");
  }
}

class TorchScriptEngine : public InferenceEngine {
 public:
  TorchScriptEngine(const std::string& path, int threads) : InferenceEngine(path), threads_(std::max(1, threads)) {
    SetTorchThreads(threads_);
    // The profiling executor spends a model's first two calls profiling and fusing (1.8 s for a
    // tiny Mask R-CNN here, against 0.2 s per call after); per-image CPU inference gains nothing from it.
    torch::jit::setGraphExecutorOptimize(false);
    try {
      module_ = Load(path);
    } catch (const std::exception& e) {
      const std::string message = TorchMessage(e);
      // A model using operators from a library not loaded yet (torchvision::nms): load it, try again.
      if (message.find("Unknown builtin op") != std::string::npos && LoadExtraOperators()) {
        try {
          module_ = Load(path);
          return;
        } catch (const std::exception& e2) {
          throw FileError(path, "not a TorchScript model LibTorch " TORCH_VERSION " can load (" + TorchMessage(e2) + ")");
        }
      }
      throw FileError(path, "not a TorchScript model LibTorch " TORCH_VERSION " can load (" + message + ")");
    }
  }

  std::vector<Tensor> Run(const std::vector<Tensor>& inputs) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    SetTorchThreads(threads_);
    try {
      torch::NoGradGuard no_grad;
      std::vector<c10::IValue> args;
      for (const Tensor& t : inputs)
        args.emplace_back(torch::from_blob(const_cast<float*>(t.values.data()), t.shape, torch::kFloat32).clone());
      const c10::IValue out = module_.forward(args);
      std::vector<at::Tensor> tensors;
      Flatten(out, &tensors);
      std::vector<Tensor> result;
      for (const at::Tensor& t : tensors) {
        const at::Tensor f = t.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
        Tensor r;
        r.shape.assign(f.sizes().begin(), f.sizes().end());
        r.values.assign(f.data_ptr<float>(), f.data_ptr<float>() + f.numel());
        result.push_back(std::move(r));
      }
      return result;
    } catch (const std::exception& e) {
      std::string shapes;
      for (const Tensor& t : inputs) shapes += (shapes.empty() ? "" : ", ") + t.ShapeText();
      throw FileError(path(), "TorchScript forward failed on input " + shapes + " (" + TorchMessage(e) + ")");
    }
  }
  EngineKind kind() const override { return EngineKind::kTorchScript; }
  int threads() const override { return threads_; }

 private:
  static torch::jit::Module Load(const std::string& path) {
    torch::jit::Module m = torch::jit::load(path, torch::kCPU);
    m.eval();
    return m;
  }

  int threads_;
  mutable std::mutex mutex_;
  mutable torch::jit::Module module_;
};

}  // namespace

std::unique_ptr<InferenceEngine> LoadTorchScript(const std::string& path, int threads) {
  return std::make_unique<TorchScriptEngine>(path, threads);
}

void SaveTorchScript(const std::string& source, const std::string& path) {
  try {
    torch::jit::Module m("flowanything_test_module");
    m.define(source);
    m.save(path);
  } catch (const std::exception& e) {
    throw FileError(path, "cannot build the TorchScript module (" + TorchMessage(e) + ")");
  }
}

}  // namespace fa
