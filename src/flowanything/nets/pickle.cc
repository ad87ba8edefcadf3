#include "flowanything/nets/pickle.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <map>
#include <unordered_map>

#include "flowanything/nets/zip.h"  // CheckpointError

namespace fa::nets {
namespace {

// Deepest nesting of containers accepted (a state dict nests 5 deep). Deeper trees would recurse
// that deep when destroyed: 200,000 TUPLE1 opcodes overflowed the stack.
constexpr int kMaxDepth = 256;

bool AllowedGlobal(const std::string& g) {
  static const char* const kAllowed[] = {
      "collections.OrderedDict", "torch._utils._rebuild_tensor_v2",
      "torch.FloatStorage",      "torch.LongStorage",
      "torch.HalfStorage",       "torch.DoubleStorage",
      "torch.IntStorage",        "torch.BoolStorage",
      "torch.BFloat16Storage",   "torch.ShortStorage",
      "torch.CharStorage",       "torch.ByteStorage",
  };
  for (const char* a : kAllowed) {
    if (g == a) return true;
  }
  return false;
}

class Unpickler {
 public:
  Unpickler(std::string_view data, const std::string& path) : d_(data), path_(path) {}

  PyRef Run() {
    for (;;) {
      const uint8_t op = U8();
      switch (op) {
        case 0x80: U8(); break;          // PROTO
        case 0x95: Bytes(8); break;      // FRAME (protocol 4)
        case '.': {                       // STOP
          if (stack_.size() != 1) Fail("STOP with " + std::to_string(stack_.size()) + " stack items");
          return stack_.back();
        }
        case '(': marks_.push_back(stack_.size()); break;  // MARK
        case '0': Pop(); break;                              // POP
        case '1': PopMark(); break;                          // POP_MARK
        case '2': Push(Top()); break;                        // DUP
        case 'N': Push(Make(PyValue::Kind::kNone)); break;
        case 0x88: case 0x89: {                              // NEWTRUE / NEWFALSE
          auto v = Make(PyValue::Kind::kBool);
          v->b = op == 0x88;
          Push(v);
          break;
        }
        case 'J': PushInt(static_cast<int32_t>(LE(4))); break;  // BININT
        case 'K': PushInt(static_cast<int64_t>(LE(1))); break;  // BININT1
        case 'M': PushInt(static_cast<int64_t>(LE(2))); break;  // BININT2
        case 0x8a: PushLong(static_cast<size_t>(LE(1))); break;  // LONG1
        case 0x8b: PushLong(static_cast<size_t>(LE(4))); break;  // LONG4
        case 'G': {                                               // BINFLOAT (big-endian)
          const std::string_view b = Bytes(8);
          uint64_t bits = 0;
          for (char c : b) bits = (bits << 8) | static_cast<uint8_t>(c);
          auto v = Make(PyValue::Kind::kFloat);
          std::memcpy(&v->f, &bits, 8);
          Push(v);
          break;
        }
        case 'X': case 'T': case 'B': PushString(static_cast<size_t>(LE(4))); break;
        case 0x8c: case 'U': case 'C': PushString(static_cast<size_t>(LE(1))); break;
        case 0x8d: case 0x8e: PushString(static_cast<size_t>(LE(8))); break;
        case ')': Push(Make(PyValue::Kind::kTuple)); break;  // EMPTY_TUPLE
        case 't': {                                            // TUPLE
          auto v = Make(PyValue::Kind::kTuple);
          v->items = PopMark();
          Adopt(*v, v->items);
          Push(v);
          break;
        }
        case 0x85: case 0x86: case 0x87: {  // TUPLE1..3
          const size_t n = static_cast<size_t>(op - 0x84);
          if (StackAboveMark() < n) Fail("TUPLE" + std::to_string(n) + " on a short stack");
          auto v = Make(PyValue::Kind::kTuple);
          v->items.assign(stack_.end() - static_cast<std::ptrdiff_t>(n), stack_.end());
          stack_.resize(stack_.size() - n);
          Adopt(*v, v->items);
          Push(v);
          break;
        }
        case ']': Push(Make(PyValue::Kind::kList)); break;  // EMPTY_LIST
        case 'l': {                                           // LIST
          auto v = Make(PyValue::Kind::kList);
          v->items = PopMark();
          Adopt(*v, v->items);
          Push(v);
          break;
        }
        case 'a': {  // APPEND
          PyRef x = Pop();
          PyValue* l = Mutable(Top(), PyValue::Kind::kList, "APPEND");
          Adopt(*l, {x});
          l->items.push_back(x);
          break;
        }
        case 'e': {  // APPENDS
          auto xs = PopMark();
          PyValue* l = Mutable(Top(), PyValue::Kind::kList, "APPENDS");
          Adopt(*l, xs);
          l->items.insert(l->items.end(), xs.begin(), xs.end());
          break;
        }
        case '}': Push(Make(PyValue::Kind::kDict)); break;  // EMPTY_DICT
        case 'd': {                                           // DICT
          auto xs = PopMark();
          auto v = Make(PyValue::Kind::kDict);
          SetItems(*v, xs);
          Push(v);
          break;
        }
        case 's': {  // SETITEM
          PyRef val = Pop();
          PyRef key = Pop();
          SetItems(*Mutable(Top(), PyValue::Kind::kDict, "SETITEM"), {key, val});
          break;
        }
        case 'u': {  // SETITEMS
          auto xs = PopMark();
          SetItems(*Mutable(Top(), PyValue::Kind::kDict, "SETITEMS"), xs);
          break;
        }
        case 'c': {  // GLOBAL "module\nname\n"
          const std::string module = Line();
          const std::string name = Line();
          PushGlobal(module + "." + name);
          break;
        }
        case 0x93: {  // STACK_GLOBAL
          PyRef name = Pop();
          PyRef module = Pop();
          if (name->kind != PyValue::Kind::kString || module->kind != PyValue::Kind::kString) {
            Fail("STACK_GLOBAL needs two strings");
          }
          PushGlobal(module->s + "." + name->s);
          break;
        }
        case 'Q': {  // BINPERSID
          auto v = Make(PyValue::Kind::kPersistentId);
          v->items.push_back(Pop());
          Adopt(*v, v->items);
          Push(v);
          break;
        }
        case 'R': {  // REDUCE
          PyRef args = Pop();
          PyRef fn = Pop();
          if (fn->kind != PyValue::Kind::kGlobal) Fail("REDUCE on something that is not a global");
          if (args->kind != PyValue::Kind::kTuple) Fail("REDUCE arguments are not a tuple");
          if (fn->s == "collections.OrderedDict") {
            if (!args->items.empty()) Fail("OrderedDict(...) with arguments is not supported");
            Push(Make(PyValue::Kind::kDict));
          } else if (fn->s == "torch._utils._rebuild_tensor_v2") {
            auto v = Make(PyValue::Kind::kReduced);
            v->s = fn->s;
            v->items = args->items;
            Adopt(*v, v->items);
            Push(v);
          } else {
            Fail("calling '" + fn->s + "' is not supported in a state dict");
          }
          break;
        }
        case 'b': {  // BUILD
          PyRef state = Pop();
          PyValue* obj = Mutable(Top(), PyValue::Kind::kDict, "BUILD");
          Adopt(*obj, {state});
          obj->state = state;
          break;
        }
        case 'q': Memo(static_cast<uint32_t>(LE(1))); break;   // BINPUT
        case 'r': Memo(static_cast<uint32_t>(LE(4))); break;   // LONG_BINPUT
        case 0x94: Memo(static_cast<uint32_t>(memo_.size())); break;  // MEMOIZE
        case 'h': Push(Get(static_cast<uint32_t>(LE(1)))); break;     // BINGET
        case 'j': Push(Get(static_cast<uint32_t>(LE(4)))); break;     // LONG_BINGET
        default: {
          char buf[8];
          std::snprintf(buf, sizeof buf, "0x%02x", op);
          Fail(std::string("unsupported pickle opcode ") + buf);
        }
      }
    }
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const {
    throw CheckpointError(path_ + ": invalid or unsupported pickle (" + what + " at byte " +
                          std::to_string(pos_) + " of data.pkl)");
  }
  PyRef Make(PyValue::Kind k) {
    auto v = std::make_shared<PyValue>();
    v->kind = k;
    node_[v.get()] = Node{};  // (an address freed earlier may come back)
    return v;
  }
  // The tree stays a tree (no cycles, which would leak and make readers of it loop) and shallow:
  // `parent` takes `children`; a child that is the parent itself is refused, as is nesting deeper
  // than kMaxDepth. Only a container that no other one holds yet may be mutated (Mutable), so no
  // child can reach its parent.
  void Adopt(PyValue& parent, const std::vector<PyRef>& children) {
    Node& p = node_[&parent];
    for (const PyRef& c : children) {
      if (c.get() == &parent) Fail("an object that contains itself");
      Node& n = node_[c.get()];
      n.held = true;
      p.depth = std::max(p.depth, n.depth + 1);
    }
    if (p.depth > kMaxDepth) Fail("objects nested deeper than " + std::to_string(kMaxDepth));
  }
  PyValue* Mutable(const PyRef& v, PyValue::Kind k, const char* op) {
    PyValue* p = Expect(v, k, op);
    if (node_[p].held) Fail(std::string(op) + " on an object already inside another one");
    return p;
  }
  uint8_t U8() {
    if (pos_ >= d_.size()) Fail("unexpected end of data");
    return static_cast<uint8_t>(d_[pos_++]);
  }
  std::string_view Bytes(size_t n) {
    if (n > d_.size() - pos_) Fail("unexpected end of data");
    std::string_view v = d_.substr(pos_, n);
    pos_ += n;
    return v;
  }
  uint64_t LE(size_t n) {
    const std::string_view b = Bytes(n);
    uint64_t v = 0;
    for (size_t k = n; k-- > 0;) v = (v << 8) | static_cast<uint8_t>(b[k]);
    return v;
  }
  std::string Line() {
    const size_t nl = d_.find('\n', pos_);
    if (nl == std::string_view::npos || nl - pos_ > 256) Fail("bad GLOBAL line");
    std::string s(d_.substr(pos_, nl - pos_));
    pos_ = nl + 1;
    return s;
  }
  void Push(PyRef v) {
    if (stack_.size() > 1'000'000) Fail("stack too deep");
    stack_.push_back(std::move(v));
  }
  size_t StackAboveMark() const {
    return stack_.size() - (marks_.empty() ? 0 : marks_.back());
  }
  PyRef Pop() {
    if (StackAboveMark() == 0) Fail("pop from an empty stack");
    PyRef v = std::move(stack_.back());
    stack_.pop_back();
    return v;
  }
  const PyRef& Top() {
    if (StackAboveMark() == 0) Fail("empty stack");
    return stack_.back();
  }
  std::vector<PyRef> PopMark() {
    if (marks_.empty()) Fail("no MARK");
    const size_t m = marks_.back();
    marks_.pop_back();
    std::vector<PyRef> xs(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m);
    return xs;
  }
  PyValue* Expect(const PyRef& v, PyValue::Kind k, const char* op) {
    if (v->kind != k) Fail(std::string(op) + " on the wrong kind of object");
    return v.get();
  }
  void SetItems(PyValue& dict, const std::vector<PyRef>& kv) {
    if (kv.size() % 2 != 0) Fail("odd number of dict items");
    Adopt(dict, kv);
    for (size_t k = 0; k < kv.size(); k += 2) dict.dict.emplace_back(kv[k], kv[k + 1]);
  }
  void PushInt(int64_t x) {
    auto v = Make(PyValue::Kind::kInt);
    v->i = x;
    Push(v);
  }
  void PushLong(size_t n) {
    if (n > 8) Fail("integer wider than 64 bits");
    const std::string_view b = Bytes(n);
    uint64_t u = 0;
    for (size_t k = n; k-- > 0;) u = (u << 8) | static_cast<uint8_t>(b[k]);
    if (n > 0 && n < 8 && (static_cast<uint8_t>(b[n - 1]) & 0x80)) u |= ~uint64_t{0} << (8 * n);
    PushInt(static_cast<int64_t>(u));
  }
  void PushString(size_t n) {
    auto v = Make(PyValue::Kind::kString);
    v->s = std::string(Bytes(n));
    Push(v);
  }
  void PushGlobal(const std::string& g) {
    if (!AllowedGlobal(g)) Fail("global '" + g + "' is not allowed in a state dict");
    auto v = Make(PyValue::Kind::kGlobal);
    v->s = g;
    Push(v);
  }
  void Memo(uint32_t k) { memo_[k] = Top(); }
  PyRef Get(uint32_t k) {
    auto it = memo_.find(k);
    if (it == memo_.end()) Fail("memo key " + std::to_string(k) + " not found");
    return it->second;
  }

  std::string_view d_;
  const std::string& path_;
  size_t pos_ = 0;
  std::vector<PyRef> stack_;
  std::vector<size_t> marks_;
  std::unordered_map<uint32_t, PyRef> memo_;
  struct Node {
    bool held = false;  // a child of some container
    int depth = 0;      // 0 for a scalar or an empty container
  };
  std::unordered_map<const PyValue*, Node> node_;
};

// ------------------------------------------------------------------------------------------------
// Writer: mirrors CPython's pickle.Pickler (protocol 2) on the objects torch.save pickles.

class Pickler {
 public:
  std::string out;

  void Op(char c) { out.push_back(c); }
  void LE(uint64_t v, int n) {
    for (int k = 0; k < n; ++k) out.push_back(static_cast<char>(v >> (8 * k)));
  }
  // Memoize the object just written (BINPUT / LONG_BINPUT).
  uint32_t Put() {
    const uint32_t k = next_memo_++;
    if (k < 256) {
      Op('q');
      LE(k, 1);
    } else {
      Op('r');
      LE(k, 4);
    }
    return k;
  }
  void Get(uint32_t k) {
    if (k < 256) {
      Op('h');
      LE(k, 1);
    } else {
      Op('j');
      LE(k, 4);
    }
  }
  void Str(const std::string& s) {
    Op('X');
    LE(s.size(), 4);
    out += s;
  }
  // A string object: `key` identifies the Python object (same key = same object = BINGET).
  void SharedStr(const std::string& key, const std::string& s) {
    auto it = memo_.find(key);
    if (it != memo_.end()) return Get(it->second);
    Str(s);
    memo_[key] = Put();
  }
  void Global(const std::string& module, const std::string& name) {
    const std::string key = "global:" + module + "." + name;
    auto it = memo_.find(key);
    if (it != memo_.end()) return Get(it->second);
    Op('c');
    out += module + "\n" + name + "\n";
    memo_[key] = Put();
  }
  void Int(int64_t x) {
    if (x >= 0 && x <= 0xff) {
      Op('K');
      LE(static_cast<uint64_t>(x), 1);
    } else if (x >= 0 && x <= 0xffff) {
      Op('M');
      LE(static_cast<uint64_t>(x), 2);
    } else if (x >= -0x80000000LL && x <= 0x7fffffffLL) {
      Op('J');
      LE(static_cast<uint64_t>(x), 4);
    } else {  // LONG1 with CPython's minimal two's-complement encoding
      std::string b;
      uint64_t u = static_cast<uint64_t>(x);
      for (int k = 0; k < 8; ++k) b.push_back(static_cast<char>(u >> (8 * k)));
      while (b.size() > 1) {
        const uint8_t last = static_cast<uint8_t>(b.back());
        const uint8_t prev = static_cast<uint8_t>(b[b.size() - 2]);
        if ((last == 0x00 && !(prev & 0x80)) || (last == 0xff && (prev & 0x80))) {
          b.pop_back();
        } else {
          break;
        }
      }
      out.push_back(static_cast<char>(0x8a));
      LE(b.size(), 1);
      out += b;
    }
  }
  void IntTuple(const std::vector<int64_t>& v) {
    if (v.empty()) return Op(')');  // EMPTY_TUPLE is not memoized
    if (v.size() > 3) Op('(');
    for (int64_t x : v) Int(x);
    if (v.size() > 3) {
      Op('t');
    } else {
      out.push_back(static_cast<char>(0x84 + v.size()));
    }
    Put();
  }
  // An empty OrderedDict() object (fresh each time).
  void NewOrderedDict() {
    Global("collections", "OrderedDict");
    Op(')');
    Op('R');
    Put();
  }

 private:
  uint32_t next_memo_ = 0;
  std::map<std::string, uint32_t> memo_;
};

}  // namespace

PyRef Unpickle(std::string_view data, const std::string& path) {
  return Unpickler(data, path).Run();
}

std::string PickleStateDict(const std::vector<PickledTensor>& tensors,
                            const std::vector<std::pair<std::string, int64_t>>& metadata) {
  Pickler p;
  p.Op(static_cast<char>(0x80));
  p.LE(2, 1);
  p.NewOrderedDict();  // the state dict itself
  constexpr size_t kBatch = 1000;  // CPython's _BATCHSIZE for SETITEMS
  for (size_t begin = 0; begin < tensors.size(); begin += kBatch) {
    const size_t end = std::min(tensors.size(), begin + kBatch);
    if (end - begin > 1) p.Op('(');
    for (size_t k = begin; k < end; ++k) {
      const PickledTensor& t = tensors[k];
      p.Str(t.name);
      p.Put();
      p.Global("torch._utils", "_rebuild_tensor_v2");
      p.Op('(');
      // persistent id ('storage', torch.XStorage, key, 'cpu', numel)
      p.Op('(');
      p.SharedStr("const:storage", "storage");
      p.Global("torch", t.storage_type);
      p.SharedStr("key:" + t.storage_key, t.storage_key);
      p.SharedStr("const:cpu", "cpu");
      p.Int(t.storage_numel);
      p.Op('t');
      p.Put();
      p.Op('Q');
      p.Int(t.offset);
      p.IntTuple(t.sizes);
      p.IntTuple(t.strides);
      p.Op(static_cast<char>(0x89));  // requires_grad=False
      p.NewOrderedDict();              // backward hooks
      p.Op('t');
      p.Put();
      p.Op('R');
      p.Put();
    }
    p.Op(end - begin > 1 ? 'u' : 's');
  }
  // state: {'_metadata': OrderedDict({prefix: {'version': v}})} then BUILD
  p.Op('}');
  p.Put();
  p.Str("_metadata");
  p.Put();
  p.NewOrderedDict();
  for (size_t begin = 0; begin < metadata.size(); begin += kBatch) {
    const size_t end = std::min(metadata.size(), begin + kBatch);
    if (end - begin > 1) p.Op('(');
    for (size_t k = begin; k < end; ++k) {
      p.Str(metadata[k].first);
      p.Put();
      p.Op('}');
      p.Put();
      p.SharedStr("const:version", "version");
      p.Int(metadata[k].second);
      p.Op('s');
    }
    p.Op(end - begin > 1 ? 'u' : 's');
  }
  p.Op('s');
  p.Op('b');
  p.Op('.');
  return p.out;
}

}  // namespace fa::nets
