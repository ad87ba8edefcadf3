// Minimal pickle support for torch state dicts (no torch dependency).
//
// Unpickler: the protocol-2 opcodes `torch.save(state_dict)` emits (plus a few cheap protocol 0-4
// extras), building a small value tree. Only the globals a state dict needs are accepted:
// collections.OrderedDict, torch._utils._rebuild_tensor_v2 and the torch.*Storage classes; any
// other global is an error (no arbitrary code paths, unlike Python's pickle).
//
// Writer: the exact byte layout Python's pickler produces for a torch 1.13 state dict (memo
// numbering included), so files we write round-trip byte for byte and load in `torch.load`.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace fa::nets {

struct PyValue;
using PyRef = std::shared_ptr<PyValue>;

struct PyValue {
  enum class Kind {
    kNone,
    kBool,
    kInt,
    kFloat,
    kString,   // str or bytes
    kTuple,
    kList,
    kDict,     // dict or OrderedDict (insertion order kept)
    kGlobal,   // str = "module.name"
    kReduced,  // a whitelisted call: str = callable "module.name", items = args
    kPersistentId,  // items[0] = the persistent id value
  };
  Kind kind = Kind::kNone;
  bool b = false;
  int64_t i = 0;
  double f = 0;
  std::string s;
  std::vector<PyRef> items;
  std::vector<std::pair<PyRef, PyRef>> dict;
  PyRef state;  // BUILD argument applied to a dict (torch's `_metadata`)
};

// Parses a pickle; `path` names the file in error messages (CheckpointError).
PyRef Unpickle(std::string_view data, const std::string& path);

// One tensor of a state dict as torch pickles it.
struct PickledTensor {
  std::string name;
  std::string storage_type;  // "FloatStorage", "LongStorage", ...
  std::string storage_key;   // "0", "1", ...: aliases share a key
  int64_t storage_numel = 0;
  int64_t offset = 0;
  std::vector<int64_t> sizes;
  std::vector<int64_t> strides;
};

// The `data.pkl` of `torch.save(state_dict)`: an OrderedDict of _rebuild_tensor_v2 calls with a
// `_metadata` attribute holding {prefix: {"version": v}} for each module prefix (given in order).
std::string PickleStateDict(const std::vector<PickledTensor>& tensors,
                            const std::vector<std::pair<std::string, int64_t>>& metadata);

}  // namespace fa::nets
