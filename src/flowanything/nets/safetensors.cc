// .safetensors reading and writing (format: 8-byte LE header length N, N bytes of JSON padded with
// spaces, then the raw little-endian tensor data; offsets are relative to the data start).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <map>
#include <set>

#include "flowanything/nets/checkpoint.h"

namespace fa::nets {
namespace {

struct DType {
  const char* name;
  torch::ScalarType type;
  int rank;  // safetensors' Dtype enum order; the writer sorts widest/rank-highest first
};
constexpr DType kDTypes[] = {
    {"BOOL", torch::kBool, 0},  {"U8", torch::kUInt8, 1},     {"I8", torch::kInt8, 2},
    {"I16", torch::kInt16, 5},  {"F16", torch::kFloat16, 7},  {"BF16", torch::kBFloat16, 8},
    {"I32", torch::kInt32, 9},  {"F32", torch::kFloat32, 11}, {"F64", torch::kFloat64, 12},
    {"I64", torch::kInt64, 13},
};

const DType* ByName(const std::string& n) {
  for (const auto& d : kDTypes) {
    if (n == d.name) return &d;
  }
  return nullptr;
}
const DType* ByType(torch::ScalarType t) {
  for (const auto& d : kDTypes) {
    if (t == d.type) return &d;
  }
  return nullptr;
}

}  // namespace

StateDict ReadSafetensors(const std::string& path) {
  const std::vector<uint8_t> bytes = ReadFileBytes(path);
  auto fail = [&](const std::string& why) { return CheckpointError(path + ": " + why); };
  if (bytes.size() < 8) throw fail("not a checkpoint (too short for a safetensors header)");
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | bytes[i];
  if (n < 2 || n > bytes.size() - 8 || n > 100'000'000) {
    throw fail("not a .pth or .safetensors checkpoint (bad safetensors header length " +
               std::to_string(n) + " for a " + std::to_string(bytes.size()) + "-byte file)");
  }
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(bytes.begin() + 8, bytes.begin() + 8 + static_cast<std::ptrdiff_t>(n));
  } catch (const nlohmann::json::exception& e) {
    throw fail(std::string("not a checkpoint (safetensors header is not valid JSON: ") + e.what() + ")");
  }
  if (!header.is_object()) throw fail("safetensors header is not a JSON object");
  const uint64_t data_start = 8 + n;
  const uint64_t data_size = bytes.size() - data_start;

  struct Item {
    std::string name;
    uint64_t begin;
    torch::Tensor tensor;
  };
  std::vector<Item> items;
  std::map<std::string, std::string> aliases;  // removed name -> kept name
  for (const auto& [name, info] : header.items()) {
    if (name == "__metadata__") {
      if (!info.is_object()) throw fail("__metadata__ is not an object");
      for (const auto& [k, v] : info.items()) {
        if (v.is_string()) aliases[k] = v.get<std::string>();
      }
      continue;
    }
    auto bad = [&](const std::string& why) { return fail("tensor '" + name + "': " + why); };
    if (!info.is_object() || !info.contains("dtype") || !info.contains("shape") ||
        !info.contains("data_offsets")) {
      throw bad("entry needs dtype, shape and data_offsets");
    }
    const auto& jd = info["dtype"];
    const auto& js = info["shape"];
    const auto& jo = info["data_offsets"];
    if (!jd.is_string()) throw bad("dtype is not a string");
    const DType* dt = ByName(jd.get<std::string>());
    if (!dt) throw bad("unsupported dtype " + jd.get<std::string>());
    if (!js.is_array() || js.size() > 16) throw bad("bad shape");
    std::vector<int64_t> shape;
    uint64_t numel = 1;
    for (const auto& d : js) {
      if (!d.is_number_unsigned() || d.get<uint64_t>() > (uint64_t{1} << 40)) throw bad("bad shape");
      shape.push_back(static_cast<int64_t>(d.get<uint64_t>()));
      numel *= d.get<uint64_t>();
      if (numel > (uint64_t{1} << 40)) throw bad("bad shape");
    }
    if (!jo.is_array() || jo.size() != 2 || !jo[0].is_number_unsigned() || !jo[1].is_number_unsigned()) {
      throw bad("bad data_offsets");
    }
    const uint64_t b = jo[0].get<uint64_t>();
    const uint64_t e = jo[1].get<uint64_t>();
    const uint64_t elem = torch::elementSize(dt->type);
    if (b > e || e > data_size) {
      throw bad("data_offsets [" + std::to_string(b) + ", " + std::to_string(e) +
                "] outside the data (" + std::to_string(data_size) + " bytes; truncated file?)");
    }
    if (e - b != numel * elem) throw bad("data size does not match its shape and dtype");
    torch::Tensor t = torch::empty(shape, torch::TensorOptions().dtype(dt->type));
    if (numel > 0) std::memcpy(t.data_ptr(), bytes.data() + data_start + b, static_cast<size_t>(e - b));
    items.push_back({name, b, t});
  }
  std::stable_sort(items.begin(), items.end(), [](const Item& a, const Item& b) { return a.begin < b.begin; });
  StateDict out;
  std::set<std::string> present;
  for (const auto& it : items) present.insert(it.name);
  for (const auto& it : items) {
    out.entries.emplace_back(it.name, it.tensor);
    // Restore the aliases that save_model removed, right after the name they alias.
    for (const auto& [removed, kept] : aliases) {
      if (kept == it.name && !present.count(removed)) {
        out.entries.emplace_back(removed, it.tensor);
        present.insert(removed);
      }
    }
  }
  return out;
}

void WriteSafetensors(const StateDict& state, const std::string& path) {
  // Group names by identical views of the same storage; keep the name sorting first.
  struct Group {
    std::string kept;
    torch::Tensor tensor;
  };
  std::map<std::string, Group> kept;           // kept name -> tensor
  std::map<std::string, std::string> removed;  // removed name -> kept name
  std::vector<std::pair<std::string, torch::Tensor>> sorted = state.entries;
  std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [name, t] : sorted) {
    if (!t.defined()) throw CheckpointError(path + ": tensor '" + name + "' is undefined");
    if (!ByType(t.scalar_type())) throw CheckpointError(path + ": tensor '" + name + "' has an unsupported dtype");
    std::string alias_of;
    for (const auto& [kn, g] : kept) {
      if (g.tensor.is_alias_of(t) && g.tensor.storage_offset() == t.storage_offset() &&
          g.tensor.sizes() == t.sizes() && g.tensor.strides() == t.strides() &&
          g.tensor.scalar_type() == t.scalar_type()) {
        alias_of = kn;
        break;
      }
    }
    if (!alias_of.empty()) {
      removed[name] = alias_of;
    } else {
      kept[name] = {name, t};
    }
  }
  std::vector<const Group*> order;
  for (const auto& [n, g] : kept) order.push_back(&g);
  std::stable_sort(order.begin(), order.end(), [](const Group* a, const Group* b) {
    const int ra = ByType(a->tensor.scalar_type())->rank;
    const int rb = ByType(b->tensor.scalar_type())->rank;
    if (ra != rb) return ra > rb;
    return a->kept < b->kept;
  });
  // Header: "__metadata__" first (sorted keys), then the tensors in data order.
  std::string json = "{";
  if (!removed.empty()) {
    nlohmann::json meta = nlohmann::json::object();
    for (const auto& [r, k] : removed) meta[r] = k;
    json += "\"__metadata__\":" + meta.dump();
  }
  uint64_t offset = 0;
  std::vector<torch::Tensor> data;
  for (const Group* g : order) {
    const torch::Tensor t = g->tensor.detach().cpu().contiguous();
    const uint64_t nbytes = static_cast<uint64_t>(t.numel()) * t.element_size();
    nlohmann::json e = nlohmann::json::object();
    e["dtype"] = ByType(t.scalar_type())->name;
    e["shape"] = t.sizes().vec();
    e["data_offsets"] = {offset, offset + nbytes};
    // Keep the key order dtype, shape, data_offsets as safetensors writes it.
    std::string entry = "{\"dtype\":" + e["dtype"].dump() + ",\"shape\":" + e["shape"].dump() +
                        ",\"data_offsets\":" + e["data_offsets"].dump() + "}";
    if (json.size() > 1) json += ",";
    json += nlohmann::json(g->kept).dump() + ":" + entry;
    offset += nbytes;
    data.push_back(t);
  }
  json += "}";
  while (json.size() % 8 != 0) json += ' ';
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw CheckpointError(path + ": cannot create file");
  uint8_t len[8];
  for (int i = 0; i < 8; ++i) len[i] = static_cast<uint8_t>(static_cast<uint64_t>(json.size()) >> (8 * i));
  f.write(reinterpret_cast<const char*>(len), 8);
  f.write(json.data(), static_cast<std::streamsize>(json.size()));
  for (const auto& t : data) {
    f.write(static_cast<const char*>(t.data_ptr()), static_cast<std::streamsize>(t.numel() * t.element_size()));
  }
  if (!f) throw CheckpointError(path + ": write error");
}

}  // namespace fa::nets
