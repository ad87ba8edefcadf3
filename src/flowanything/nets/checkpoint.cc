// .pth reading/writing and loading state dicts into modules.
#include "flowanything/nets/checkpoint.h"

#include <torch/nn/functional/batchnorm.h>
#include <torch/nn/functional/instancenorm.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/instancenorm.h>
#include <torch/utils.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>

#include "flowanything/nets/pickle.h"
#include "flowanything/nets/zip.h"

namespace fa::nets {
namespace {

struct StorageKind {
  const char* name;  // torch.XStorage
  torch::ScalarType dtype;
};
constexpr StorageKind kStorageKinds[] = {
    {"FloatStorage", torch::kFloat32}, {"LongStorage", torch::kInt64},
    {"HalfStorage", torch::kFloat16},  {"DoubleStorage", torch::kFloat64},
    {"IntStorage", torch::kInt32},     {"BoolStorage", torch::kBool},
    {"BFloat16Storage", torch::kBFloat16}, {"ShortStorage", torch::kInt16},
    {"CharStorage", torch::kInt8},     {"ByteStorage", torch::kUInt8},
};

std::string ShapeString(torch::IntArrayRef s) {
  std::ostringstream o;
  o << "[";
  for (size_t i = 0; i < s.size(); ++i) o << (i ? ", " : "") << s[i];
  o << "]";
  return o.str();
}

// Reads a tuple of non-negative ints (sizes/strides).
std::vector<int64_t> IntTuple(const PyRef& v, const std::string& path, const std::string& what) {
  if (v->kind != PyValue::Kind::kTuple) throw CheckpointError(path + ": " + what + " is not a tuple");
  std::vector<int64_t> out;
  for (const auto& x : v->items) {
    if (x->kind != PyValue::Kind::kInt || x->i < 0 || x->i > (int64_t{1} << 40)) {
      throw CheckpointError(path + ": " + what + " holds an invalid value");
    }
    out.push_back(x->i);
  }
  return out;
}

}  // namespace

const torch::Tensor* StateDict::Find(const std::string& name) const {
  for (const auto& [n, t] : entries) {
    if (n == name) return &t;
  }
  return nullptr;
}

StateDict ReadPth(const std::string& path) {
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  if (!ZipReader::LooksLikeZip(bytes)) {
    if (!bytes.empty() && bytes[0] == 0x80) {
      throw CheckpointError(path + ": legacy (pre-1.6, non-zip) torch serialization is not supported;"
                                   " re-save it with a newer torch.save");
    }
    throw CheckpointError(path + ": not a torch checkpoint (not a zip archive)");
  }
  const ZipReader zip(bytes, path);
  // The record folder is the file stem at save time: find "<stem>/data.pkl".
  const ZipReader::Entry* pkl = nullptr;
  std::string stem;
  for (const auto& e : zip.entries()) {
    const size_t slash = e.name.find('/');
    if (slash != std::string::npos && e.name.substr(slash) == "/data.pkl") {
      if (pkl) throw CheckpointError(path + ": more than one data.pkl in the archive");
      pkl = &e;
      stem = e.name.substr(0, slash);
    }
  }
  if (!pkl) throw CheckpointError(path + ": not a torch checkpoint (no <name>/data.pkl record)");
  if (const auto* bo = zip.Find(stem + "/byteorder")) {
    const auto b = zip.Read(*bo);
    if (std::string(b.begin(), b.end()) != "little") {
      throw CheckpointError(path + ": big-endian checkpoints are not supported");
    }
  }
  const std::vector<uint8_t> pkl_bytes = zip.Read(*pkl);
  const PyRef root = Unpickle(
      std::string_view(reinterpret_cast<const char*>(pkl_bytes.data()), pkl_bytes.size()), path);
  if (root->kind != PyValue::Kind::kDict) {
    throw CheckpointError(path + ": the pickle is not a state dict (not a dict)");
  }

  StateDict out;
  std::unordered_map<std::string, torch::Tensor> storages;  // key -> 1-D storage tensor
  for (const auto& [key, value] : root->dict) {
    if (key->kind != PyValue::Kind::kString) throw CheckpointError(path + ": a state-dict key is not a string");
    const std::string& name = key->s;
    auto bad = [&](const std::string& why) {
      return CheckpointError(path + ": entry '" + name + "' is not a plain tensor (" + why + ")");
    };
    if (value->kind != PyValue::Kind::kReduced || value->items.size() < 4) throw bad("not _rebuild_tensor_v2");
    const auto& args = value->items;
    if (args[0]->kind != PyValue::Kind::kPersistentId) throw bad("no storage");
    const PyRef& pid = args[0]->items.at(0);
    if (pid->kind != PyValue::Kind::kTuple || pid->items.size() != 5 ||
        pid->items[0]->kind != PyValue::Kind::kString || pid->items[0]->s != "storage" ||
        pid->items[1]->kind != PyValue::Kind::kGlobal || pid->items[2]->kind != PyValue::Kind::kString ||
        pid->items[4]->kind != PyValue::Kind::kInt) {
      throw bad("bad storage persistent id");
    }
    const std::string& storage_class = pid->items[1]->s;
    const std::string& storage_key = pid->items[2]->s;
    const int64_t numel = pid->items[4]->i;
    const StorageKind* kind = nullptr;
    for (const auto& k : kStorageKinds) {
      if (storage_class == std::string("torch.") + k.name) kind = &k;
    }
    if (!kind) throw bad("storage type " + storage_class);
    if (numel < 0) throw bad("negative storage size");
    if (args[1]->kind != PyValue::Kind::kInt || args[1]->i < 0) throw bad("bad storage offset");
    const int64_t offset = args[1]->i;
    const std::vector<int64_t> sizes = IntTuple(args[2], path, "size of '" + name + "'");
    const std::vector<int64_t> strides = IntTuple(args[3], path, "stride of '" + name + "'");
    if (sizes.size() != strides.size()) throw bad("size and stride ranks differ");

    auto it = storages.find(storage_key);
    if (it == storages.end()) {
      const ZipReader::Entry* rec = zip.Find(stem + "/data/" + storage_key);
      if (!rec) throw bad("storage record data/" + storage_key + " is missing");
      const size_t elem = torch::elementSize(kind->dtype);
      uint64_t want = 0;  // numel is the file's: the product may overflow
      if (__builtin_mul_overflow(static_cast<uint64_t>(numel), elem, &want) || rec->uncompressed_size != want) {
        throw bad("storage record data/" + storage_key + " has " + std::to_string(rec->uncompressed_size) +
                  " bytes, expected " + std::to_string(numel) + " x " + std::to_string(elem));
      }
      torch::Tensor storage = torch::empty({numel}, torch::TensorOptions().dtype(kind->dtype));
      if (rec->method == 0) {
        const std::string_view v = zip.View(*rec);
        std::memcpy(storage.data_ptr(), v.data(), v.size());
      } else {
        const std::vector<uint8_t> v = zip.Read(*rec);
        std::memcpy(storage.data_ptr(), v.data(), v.size());
      }
      it = storages.emplace(storage_key, storage).first;
    } else if (it->second.scalar_type() != kind->dtype || it->second.numel() != numel) {
      throw bad("storage " + storage_key + " is used with two different types or sizes");
    }
    // The view must stay inside its storage. In 128 bits: sizes and strides go up to 2^40 each, the
    // offset to 2^63 (int64_t overflowed here, undefined behaviour).
    __int128 last = offset;
    bool empty = false;
    for (size_t d = 0; d < sizes.size(); ++d) {
      if (sizes[d] == 0) empty = true;
      last += static_cast<__int128>(sizes[d] - 1) * strides[d];
    }
    if (!empty && last >= numel) throw bad("view runs past the end of its storage");
    out.entries.emplace_back(name, it->second.as_strided(sizes, strides, offset));
  }
  // _metadata: {prefix: {"version": v}}
  if (root->state && root->state->kind == PyValue::Kind::kDict) {
    for (const auto& [k, v] : root->state->dict) {
      if (k->kind != PyValue::Kind::kString || k->s != "_metadata" || v->kind != PyValue::Kind::kDict) continue;
      for (const auto& [prefix, fields] : v->dict) {
        if (prefix->kind != PyValue::Kind::kString || fields->kind != PyValue::Kind::kDict) continue;
        for (const auto& [fk, fv] : fields->dict) {
          if (fk->kind == PyValue::Kind::kString && fk->s == "version" && fv->kind == PyValue::Kind::kInt) {
            out.metadata.emplace_back(prefix->s, fv->i);
          }
        }
      }
    }
  }
  return out;
}

StateDict ReadCheckpoint(const std::string& path) {
  std::vector<uint8_t> head(8, 0);
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw CheckpointError(path + ": cannot open file");
    in.read(reinterpret_cast<char*>(head.data()), 8);
    head.resize(static_cast<size_t>(in.gcount()));
  }
  if (ZipReader::LooksLikeZip(head) || (!head.empty() && head[0] == 0x80)) return ReadPth(path);
  return ReadSafetensors(path);
}

std::vector<uint8_t> PthBytes(const StateDict& state, const std::string& stem) {
  // Storages in first-use order get keys "0", "1", ...; aliases (same storage) share a key.
  std::vector<PickledTensor> pickled;
  std::vector<std::pair<std::string, torch::Tensor>> storages;  // key -> contiguous bytes
  std::map<const void*, std::string> key_of;                     // StorageImpl -> key
  // A tensor on another device (a GPU) as the same view of a CPU copy of its whole storage, copied
  // once per storage: aliases keep sharing one storage, so the file is the one the CPU writes.
  std::map<const void*, torch::Tensor> host_storage;
  auto on_host = [&](const torch::Tensor& in) {
    const torch::Tensor d = in.detach();
    if (d.device().is_cpu()) return d;
    auto it = host_storage.find(d.storage().unsafeGetStorageImpl());
    if (it == host_storage.end()) {
      const int64_t n = static_cast<int64_t>(d.storage().nbytes() / d.element_size());
      const torch::Tensor whole = torch::empty({0}, d.options()).set_(d.storage(), 0, {n}, {1});
      it = host_storage.emplace(d.storage().unsafeGetStorageImpl(), whole.cpu()).first;
    }
    return it->second.as_strided(d.sizes(), d.strides(), d.storage_offset());
  };
  for (const auto& [name, tensor_in] : state.entries) {
    if (!tensor_in.defined()) throw CheckpointError(stem + ": tensor '" + name + "' is undefined");
    const torch::Tensor t = on_host(tensor_in);
    const StorageKind* kind = nullptr;
    for (const auto& k : kStorageKinds) {
      if (k.dtype == t.scalar_type()) kind = &k;
    }
    if (!kind) throw CheckpointError(stem + ": tensor '" + name + "' has an unsupported dtype");
    const void* impl = t.storage().unsafeGetStorageImpl();
    PickledTensor p;
    p.name = name;
    p.storage_type = kind->name;
    auto it = key_of.find(impl);
    if (it == key_of.end()) {
      const std::string key = std::to_string(key_of.size());
      it = key_of.emplace(impl, key).first;
      const int64_t n = static_cast<int64_t>(t.storage().nbytes() / t.element_size());
      torch::Tensor whole = torch::empty({n}, t.options());
      std::memcpy(whole.data_ptr(), t.storage().data_ptr().get(), static_cast<size_t>(n) * t.element_size());
      storages.emplace_back(key, whole);
    }
    p.storage_key = it->second;
    p.storage_numel = static_cast<int64_t>(t.storage().nbytes() / t.element_size());
    p.offset = t.storage_offset();
    p.sizes = t.sizes().vec();
    p.strides = t.strides().vec();
    pickled.push_back(std::move(p));
  }
  ZipWriter zip("");
  zip.Add(stem + "/data.pkl", PickleStateDict(pickled, state.metadata));
  std::sort(storages.begin(), storages.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [key, t] : storages) {
    zip.Add(stem + "/data/" + key,
            std::string_view(static_cast<const char*>(t.data_ptr()), t.numel() * t.element_size()));
  }
  zip.Add(stem + "/version", "3\n");
  zip.Finish();
  return zip.bytes();
}

void WritePth(const StateDict& state, const std::string& path) {
  const std::string stem = std::filesystem::path(path).stem().string();
  std::vector<uint8_t> bytes;
  try {
    bytes = PthBytes(state, stem);
  } catch (const CheckpointError& e) {
    throw CheckpointError(path + ": " + e.what());
  }
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw CheckpointError(path + ": cannot create file");
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!f) throw CheckpointError(path + ": write error");
}

// ------------------------------------------------------------------------------------------------

namespace {

void CollectState(const torch::nn::Module& m, const std::string& prefix, StateDict& out) {
  const bool is_norm = dynamic_cast<const torch::nn::BatchNorm2dImpl*>(&m) != nullptr ||
                       dynamic_cast<const torch::nn::InstanceNorm2dImpl*>(&m) != nullptr;
  out.metadata.emplace_back(prefix.empty() ? "" : prefix.substr(0, prefix.size() - 1), is_norm ? 2 : 1);
  for (const auto& p : m.named_parameters(/*recurse=*/false)) out.entries.emplace_back(prefix + p.key(), p.value());
  for (const auto& b : m.named_buffers(/*recurse=*/false)) out.entries.emplace_back(prefix + b.key(), b.value());
  for (const auto& c : m.named_children()) CollectState(*c.value(), prefix + c.key() + ".", out);
}

}  // namespace

StateDict ModuleStateDict(const torch::nn::Module& module) {
  StateDict out;
  CollectState(module, "", out);
  return out;
}

void LoadStateDict(torch::nn::Module& module, const StateDict& state, const std::string& path) {
  const StateDict target = ModuleStateDict(module);
  // File names without a DataParallel "module." prefix.
  std::map<std::string, const torch::Tensor*> file;
  std::vector<std::string> duplicates;
  for (const auto& [name, t] : state.entries) {
    const std::string n = name.rfind("module.", 0) == 0 ? name.substr(7) : name;
    if (!file.emplace(n, &t).second) duplicates.push_back(name);
  }
  // Model names aliasing each other (same TensorImpl) form one group.
  std::map<const void*, std::vector<std::string>> groups;
  for (const auto& [name, t] : target.entries) groups[t.unsafeGetTensorImpl()].push_back(name);

  std::vector<std::string> missing, shape_errors;
  std::set<std::string> used;
  std::vector<std::pair<torch::Tensor, const torch::Tensor*>> copies;
  for (const auto& [name, t] : target.entries) {
    const auto& group = groups[t.unsafeGetTensorImpl()];
    const torch::Tensor* src = nullptr;
    for (const auto& alias : group) {  // own name first if present, else any alias
      auto it = file.find(alias);
      if (it != file.end() && (alias == name || !src)) src = it->second;
      if (it != file.end()) used.insert(alias);
    }
    auto own = file.find(name);
    if (own != file.end()) src = own->second;
    if (!src) {
      missing.push_back(name + " " + ShapeString(t.sizes()));
      continue;
    }
    if (src->sizes() != t.sizes()) {
      shape_errors.push_back(name + ": expected " + ShapeString(t.sizes()) + ", found " +
                             ShapeString(src->sizes()));
      continue;
    }
    copies.emplace_back(t, src);
  }
  std::vector<std::string> unexpected;
  for (const auto& [name, t] : file) {
    if (!used.count(name)) unexpected.push_back(name + " " + ShapeString(t->sizes()));
  }
  if (!missing.empty() || !shape_errors.empty() || !unexpected.empty() || !duplicates.empty()) {
    std::ostringstream msg;
    msg << path << ": checkpoint does not match the model";
    auto list = [&](const char* title, const std::vector<std::string>& v) {
      if (v.empty()) return;
      msg << "\n  " << title << " (" << v.size() << "):";
      for (const auto& s : v) msg << "\n    " << s;
    };
    list("missing keys", missing);
    list("unexpected keys", unexpected);
    list("wrong shapes", shape_errors);
    list("duplicate keys (with and without 'module.')", duplicates);
    throw CheckpointError(msg.str());
  }
  torch::NoGradGuard no_grad;
  for (auto& [dst, src] : copies) dst.copy_(*src);
}

}  // namespace fa::nets
