#include "flowanything/train/train_options.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <sstream>
#include <type_traits>
#include <set>

#include "flowanything/io/file.h"
#include "flowanything/train/data_spec.h"
#include "flowanything/util/error.h"
#include "flowanything/util/format.h"

namespace fa::train {
namespace {

void Range(const char* field, double v, double lo, double hi) {
  if (!std::isfinite(v) || v < lo || v > hi)
    throw OptionError(field, ": " + std::to_string(v) + " is outside [" + std::to_string(lo) + ", " +
                                 std::to_string(hi) + "]");
}

const std::set<std::string>& ValidationKinds() {
  static const std::set<std::string> k = {"sintel", "kitti", "generated", "middlebury"};
  return k;
}

// cpu, cuda, cuda:N (N up to 3 digits) or auto: the syntax only; the plugin checks the machine.
bool IsDeviceName(const std::string& s) {
  if (s == "cpu" || s == "cuda" || s == "auto") return true;
  if (s.size() < 6 || s.size() > 8 || s.compare(0, 5, "cuda:") != 0) return false;
  return std::all_of(s.begin() + 5, s.end(), [](unsigned char c) { return std::isdigit(c); });
}

bool IsJsonPath(const std::string& s) { return s.size() > 5 && s.compare(s.size() - 5, 5, ".json") == 0; }

}  // namespace

bool IsSeaRaftModel(const std::string& model) {
  if (IsJsonPath(model)) return true;
  std::string n = model;
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  std::replace(n.begin(), n.end(), '_', '-');
  for (const char* s : {"sea-raft-s", "sea-raft-m", "sea-raft-l", "searaft-s", "searaft-m", "searaft-l"})
    if (n == s) return true;
  return false;
}

bool IsFlowFormerModel(const std::string& model) {
  std::string n = model;
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  std::replace(n.begin(), n.end(), '_', '-');
  return n == "flowformer++" || n == "flowformerpp" || n == "flowformer-pp";
}

std::string ApplyModelDefaults(const std::set<std::string>& given, TrainOptions* o) {
  auto free = [&](const char* field) { return !given.count(field); };
  if (IsFlowFormerModel(o->model)) {  // configs/things.py: the stage the released things checkpoint ends
    std::vector<std::string> set;
    auto put = [&](const char* field, auto* dst, auto value, const std::string& text) {
      if (!free(field)) return;
      *dst = value;
      set.push_back(text);
    };
    if (free("crop")) {
      o->crop_h = 432;
      o->crop_w = 960;
      set.push_back("crop 432x960");
    }
    put("batch", &o->batch, 6, "batch 6");
    put("lr", &o->lr, 1.25e-4, "lr 0.000125");
    put("wd", &o->wd, 1e-4, "wd 0.0001");
    put("epsilon", &o->epsilon, 1e-8, "epsilon 1e-08");
    put("clip", &o->clip, 1.0, "clip 1");
    put("gamma", &o->gamma, 0.8, "gamma 0.8");
    put("max_flow", &o->max_flow, 400.0, "max_flow 400");
    std::string text;
    for (const std::string& s : set) text += (text.empty() ? "" : ", ") + s;
    return text;
  }
  if (!IsJsonPath(o->model)) {
    if (!IsSeaRaftModel(o->model) || !free("gamma") || o->gamma == 0.85) return "";
    o->gamma = 0.85;
    return "gamma 0.85";
  }
  const std::string& path = o->model;
  const std::vector<unsigned char> bytes = ReadFileBytes(path, 1 << 20);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(bytes.begin(), bytes.end());
  } catch (const nlohmann::json::exception& ex) {
    throw FileError(path, std::string("is not valid JSON: ") + ex.what());
  }
  if (!j.is_object()) throw FileError(path, "is not a JSON object (a SEA-RAFT config)");
  std::vector<std::string> set;
  auto has = [&](const char* key) { return j.contains(key) && !j[key].is_null(); };
  auto bad = [&](const char* key, const char* want) {
    return FileError(path, std::string("field '") + key + "' must be " + want);
  };
  auto number = [&](const char* key, const char* field, double* dst) {
    if (!has(key) || !free(field)) return;
    if (!j[key].is_number()) throw bad(key, "a number");
    *dst = j[key].get<double>();
    set.push_back(std::string(field) + " " + FormatNumber(*dst));
  };
  auto integer = [&](const char* key, const char* field, auto* dst) {
    if (!has(key) || !free(field)) return;
    const nlohmann::json& v = j[key];
    if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > 1'000'000'000) throw bad(key, "a non-negative integer");
    *dst = static_cast<std::remove_pointer_t<decltype(dst)>>(v.get<int64_t>());
    set.push_back(std::string(field) + " " + std::to_string(*dst));
  };
  number("gamma", "gamma", &o->gamma);
  number("lr", "lr", &o->lr);
  number("wdecay", "wd", &o->wd);
  number("clip", "clip", &o->clip);
  number("epsilon", "epsilon", &o->epsilon);
  integer("batch_size", "batch", &o->batch);
  integer("num_steps", "steps", &o->steps);
  integer("iters", "iters", &o->iters);
  if (has("image_size") && free("crop")) {
    const nlohmann::json& v = j["image_size"];
    if (!v.is_array() || v.size() != 2 || !v[0].is_number_integer() || !v[1].is_number_integer() ||
        v[0].get<int64_t>() < 1 || v[1].get<int64_t>() < 1 || v[0].get<int64_t>() > 8192 || v[1].get<int64_t>() > 8192)
      throw bad("image_size", "[height, width]");
    o->crop_h = v[0].get<int>();
    o->crop_w = v[1].get<int>();
    set.push_back("crop " + std::to_string(o->crop_h) + "x" + std::to_string(o->crop_w));
  }
  if (set.empty()) return "";
  std::string text;
  for (const std::string& s : set) text += (text.empty() ? "" : ", ") + s;
  return text;
}

void TrainOptions::Check() const {
  if (model.empty()) throw OptionError("model", ": is empty");
  if (data.empty() && !resume) throw OptionError("data", ": is empty (give a data spec, e.g. fa:out/set)");
  if (!data.empty()) ParseDataSpec(data);
  if (out.empty()) throw OptionError("out", ": is empty (give the run folder)");
  Range("steps", static_cast<double>(steps), 1, 1e9);
  Range("batch", batch, 1, 4096);
  Range("crop_h", crop_h, 128, 8192);
  Range("crop_w", crop_w, 128, 8192);
  // RAFT's forward needs the crop in multiples of 8; SEA-RAFT's pads its input (as the official).
  if ((crop_h % 8 || crop_w % 8) && !IsSeaRaftModel(model))
    throw OptionError("crop", ": both sides must be multiples of 8 for " + model + " (" + std::to_string(crop_h) + "x" +
                                  std::to_string(crop_w) + ")");
  Range("lr", lr, 1e-12, 1);
  Range("wd", wd, 0, 10);
  Range("epsilon", epsilon, 1e-30, 1);
  Range("clip", clip, -1, 1e6);
  Range("gamma", gamma, 1e-6, 1);
  Range("max_flow", max_flow, 1e-3, 1e6);
  Range("iters", iters, 0, 64);
  if (freeze_bn != "auto" && freeze_bn != "yes" && freeze_bn != "no")
    throw OptionError("freeze_bn", ": '" + freeze_bn + "' is not auto, yes or no");
  Range("threads", threads, 0, 1024);
  Range("workers", workers, 1, 64);
  if (!IsDeviceName(device)) throw OptionError("device", ": '" + device + "' is not cpu, cuda, cuda:N or auto");
  if (precision != "fp32" && precision != "bf16" && precision != "fp16")
    throw OptionError("precision", ": '" + precision + "' is not fp32, bf16 or fp16");
  Range("checkpoint_every", static_cast<double>(checkpoint_every), 1, 1e9);
  Range("keep_checkpoints", keep_checkpoints, 1, 1000);
  Range("val_every", static_cast<double>(val_every), 0, 1e9);
  Range("val_max_pairs", val_max_pairs, 0, 1e9);
  Range("val_iters", val_iters, 0, 64);
  Range("log_every", static_cast<double>(log_every), 1, 1e9);
  for (const auto& v : val) {
    if (!ValidationKinds().count(v.kind))
      throw OptionError("val", ": kind '" + v.kind + "' is not sintel, kitti, middlebury or generated");
    if (v.path.empty()) throw OptionError("val", ": empty path");
  }
}

const std::vector<TrainField>& TrainFields() {
  using O = TrainOptions;
  static const std::vector<TrainField> f = {
      {"model", "raft | raft-small | sea-raft-s | sea-raft-m | sea-raft-l | flowformer++ | SEA-RAFT CONFIG.json (its gamma, lr, wdecay,\n"
                "image_size, batch_size, num_steps, iters, clip and epsilon are the defaults of those fields)", &O::model},
      {"init", "Start from this checkpoint (.pth / .safetensors, e.g. the released weights); default: random init", &O::init},
      {"data", "Data spec: [KIND:]PATH[*WEIGHT] joined by '+', e.g. fa:out/set*2+kitti:/data/kitti. Kinds: fa (a generated\n"
               "dataset, any layout; the default for a bare path), chairs, things, things-clean, sintel, sintel-clean, sintel-final,\n"
               "kitti, hd1k, spring", &O::data},
      {"out", "Run folder: config.json, log.jsonl, checkpoints/, final.pth", &O::out},
      {"steps", "Optimizer steps", &O::steps},
      {"batch", "Global batch (over all processes)", &O::batch},
      {"lr", "OneCycle maximum learning rate", &O::lr},
      {"wd", "AdamW weight decay", &O::wd},
      {"epsilon", "AdamW epsilon", &O::epsilon},
      {"clip", "Gradient-norm clip (0: off)", &O::clip},
      {"gamma", "Sequence-loss decay (default: RAFT 0.8; SEA-RAFT 0.85 or its config's)", &O::gamma},
      {"max_flow", "GT flow longer than this is left out of the loss", &O::max_flow},
      {"iters", "Refinement iterations per forward (0: the model's, RAFT 12, SEA-RAFT 4)", &O::iters},
      {"freeze_bn", "auto (RAFT: frozen when fine-tuning from an init checkpoint; SEA-RAFT: never) | yes | no", &O::freeze_bn},
      {"seed", "Seed of the data order, augmentation and random init", &O::seed},
      {"threads", "LibTorch threads per process (0: cores / local processes)", &O::threads},
      {"workers", "Data-loading threads", &O::workers},
      {"device", "cpu | cuda | cuda:N | auto (a GPU when this build has CUDA and the machine one); data-parallel CUDA runs\n"
                 "use one GPU per process (cuda:LOCAL_RANK)", &O::device},
      {"precision", "fp32 | bf16 (autocast) | fp16 (autocast with a loss scaler; CUDA only); fp32 as the official trainers",
       &O::precision},
      {"checkpoint_every", "Steps between checkpoints", &O::checkpoint_every},
      {"keep_checkpoints", "Newest checkpoints kept", &O::keep_checkpoints},
      {"val_every", "Steps between validations (0: at the end only)", &O::val_every},
      {"val_max_pairs", "At most this many pairs per validation set (0: all)", &O::val_max_pairs},
      {"val_iters", "Iterations at validation (0: the official protocol's: RAFT sintel 32, others 24; SEA-RAFT its config's)",
       &O::val_iters},
      {"log_every", "Steps between lines of log.jsonl", &O::log_every},
  };
  return f;
}

nlohmann::json ToJson(const TrainOptions& o) {
  nlohmann::json j;
  for (const TrainField& f : TrainFields()) std::visit([&](auto m) { j[f.name] = o.*m; }, f.member);
  j["crop"] = {o.crop_h, o.crop_w};
  j["augment"] = o.augment;
  nlohmann::json val = nlohmann::json::array();
  for (const auto& v : o.val) val.push_back(v.kind + ":" + v.path);
  j["val"] = val;
  return j;
}

namespace {

// `v` into *dst, or OptionError("config", ...) naming field `k` and what it must be.
void ReadJsonValue(const std::string& k, const nlohmann::json& v, std::string* dst) {
  if (!v.is_string()) throw OptionError("config", ": field '" + k + "' must be a string");
  *dst = v.get<std::string>();
}
void ReadJsonValue(const std::string& k, const nlohmann::json& v, double* dst) {
  if (!v.is_number()) throw OptionError("config", ": field '" + k + "' must be a number");
  *dst = v.get<double>();
}
template <typename T>
void ReadJsonValue(const std::string& k, const nlohmann::json& v, T* dst) {
  if (!v.is_number_integer() && !v.is_number_unsigned()) throw OptionError("config", ": field '" + k + "' must be an integer");
  // No silent wrap-around: the value must fit the field.
  const bool fits = v.is_number_unsigned()
                        ? v.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<T>::max())
                        : (std::is_signed_v<T> ? v.get<int64_t>() >= static_cast<int64_t>(std::numeric_limits<T>::min()) &&
                                                     v.get<int64_t>() <= static_cast<int64_t>(std::numeric_limits<T>::max())
                                               : v.get<int64_t>() >= 0);
  if (!fits) throw OptionError("config", ": field '" + k + "' must be an integer in range");
  *dst = v.get<T>();
}

}  // namespace

void FromJson(const nlohmann::json& j, TrainOptions* o) {
  if (!j.is_object()) throw OptionError("config", ": is not a JSON object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    const nlohmann::json& v = it.value();
    auto bad = [&](const char* want) { return OptionError("config", ": field '" + k + "' must be " + want); };
    const auto field = std::find_if(TrainFields().begin(), TrainFields().end(), [&](const TrainField& f) { return k == f.name; });
    if (field != TrainFields().end()) {
      std::visit([&](auto m) { ReadJsonValue(k, v, &(o->*m)); }, field->member);
    } else if (k == "crop") {
      if (!v.is_array() || v.size() != 2 || !v[0].is_number_integer() || !v[1].is_number_integer())
        throw bad("[height, width]");
      o->crop_h = v[0].get<int>();
      o->crop_w = v[1].get<int>();
    } else if (k == "augment") {
      if (!v.is_boolean()) throw bad("true or false");
      o->augment = v.get<bool>();
    } else if (k == "val") {
      if (!v.is_array()) throw bad("a list of \"KIND:PATH\" strings");
      o->val.clear();
      for (const auto& s : v) {
        if (!s.is_string()) throw bad("a list of \"KIND:PATH\" strings");
        o->val.push_back(ParseValidationSet(s.get<std::string>()));
      }
    } else {
      throw OptionError("config", ": unknown field '" + k + "'");
    }
  }
}

ValidationSet ParseValidationSet(const std::string& text) {
  const size_t colon = text.find(':');
  if (colon != std::string::npos && colon > 0) {
    const std::string kind = text.substr(0, colon);
    if (ValidationKinds().count(kind)) return {kind, text.substr(colon + 1)};
    // "things:/d" or "sintel-final:/d" is a mistyped kind, not a folder named "things:": say so now
    // rather than at the first validation. (A one-letter prefix stays a path.)
    bool word = kind.size() > 1;
    for (unsigned char c : kind) word = word && (std::isalnum(c) || c == '-');
    if (word)
      throw OptionError("val", ": '" + text + "': unknown kind '" + kind + "' (sintel, kitti, middlebury, generated)");
  }
  return {"generated", text};
}


}  // namespace fa::train
