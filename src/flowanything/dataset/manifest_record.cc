#include "flowanything/dataset/manifest_record.h"

#include <set>

#include "flowanything/util/error.h"

namespace fa {
namespace {

using Json = nlohmann::json;

// Type-checked field access; errors name where and the field.
class Fields {
 public:
  Fields(const Json& j, std::string where) : j_(j), where_(std::move(where)) {}
  bool Has(const char* k) const { return j_.contains(k) && !j_[k].is_null(); }
  [[noreturn]] void Fail(const std::string& field, const char* what) const {
    throw Error(where_ + ": field '" + field + "' must be " + what);
  }
  const Json& At(const char* k) const { return j_[k]; }
  std::string String(const char* k, bool required = false) const {
    if (!Has(k)) {
      if (required) Fail(k, "present (a string)");
      return {};
    }
    if (!j_[k].is_string()) Fail(k, "a string");
    return j_[k].get<std::string>();
  }
  template <typename T>
  T Integer(const char* k) const {
    if (!Has(k)) return T{};
    if (!j_[k].is_number_integer()) Fail(k, "an integer");
    return j_[k].get<T>();
  }
  double Number(const Json& v, const std::string& field) const {
    if (!v.is_number()) Fail(field, "a number");
    return v.get<double>();
  }
  void Numbers(const Json& v, const std::string& field, size_t n, double* out) const {
    if (!v.is_array() || v.size() != n) Fail(field, n == 9 ? "an array of 9 numbers" : n == 3 ? "an array of 3 numbers" : "an array of 2 numbers");
    for (size_t i = 0; i < n; ++i) out[i] = Number(v[i], field);
  }
  Rigid3 Motion(const Json& obj, const std::string& prefix) const {
    Rigid3 m;
    if (obj.contains("R")) Numbers(obj["R"], prefix + "R", 9, m.R.val);
    if (obj.contains("t")) Numbers(obj["t"], prefix + "t", 3, m.t.val);
    return m;
  }
  const std::string& where() const { return where_; }

 private:
  const Json& j_;
  std::string where_;
};

const std::set<std::string>& KnownFields() {
  static const std::set<std::string> k = {"id", "source", "depth", "depth_kind", "seed", "pair", "width", "height",
                                          "intrinsics", "R", "t", "planes", "disparity_range", "files", "objects",
                                          "objects_requested", "objects_placed", "filler", "fill_fraction",
                                          "motion_redraws", "motion_scale", "segments", "stats", "shard"};
  return k;
}

}  // namespace

Json MotionJson(const Rigid3& m) {
  Json r = Json::array(), t = Json::array();
  for (int i = 0; i < 9; ++i) r.push_back(m.R.val[i]);
  for (int i = 0; i < 3; ++i) t.push_back(m.t[i]);
  return {{"R", r}, {"t", t}};
}

Json IntrinsicsJson(const Intrinsics& k) { return {{"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}}; }

Json ManifestRecord::ToJson() const {
  Json file_map = Json::object();
  for (const auto& [role, path] : files) file_map[role] = path;
  Json segs = Json::array();
  for (const SegmentEntry& s : segments) {
    Json j = MotionJson(s.motion);
    j["label"] = s.label;
    j["instance"] = s.instance;
    j["area"] = s.area;
    if (s.own) j["own"] = MotionJson(*s.own);
    segs.push_back(j);
  }
  const Json m = MotionJson(motion);
  Json line = extra.is_object() ? extra : Json::object();
  line.update(Json{
      {"id", id},
      {"source", source},
      {"depth", depth},
      {"depth_kind", depth_kind},
      {"seed", seed},
      {"pair", pair},
      {"width", width},
      {"height", height},
      {"intrinsics", IntrinsicsJson(intrinsics)},
      {"R", m["R"]},
      {"t", m["t"]},
      {"planes", planes},
      {"disparity_range", {disparity_min, disparity_max}},
      {"files", file_map},
      {"objects", objects},
      {"objects_requested", objects_requested},
      {"objects_placed", objects},
      {"filler", filler},
      {"fill_fraction", fill.fill_fraction},
      {"motion_redraws", fill.redraws},
      {"motion_scale", fill.motion_scale},
      {"segments", segs},
      {"stats",
       {{"flow_mean", stats.flow_mean},
        {"flow_max", stats.flow_max},
        {"occluded_fraction", stats.occluded_fraction},
        {"hole_fraction", stats.hole_fraction},
        {"out_of_frame_fraction", out_of_frame_fraction}}},
  });
  if (!shard.empty()) line["shard"] = shard;
  return line;
}

ManifestRecord ManifestRecord::FromJson(const Json& j, const std::string& where) {
  if (!j.is_object()) throw Error(where + ": not a JSON object");
  const Fields f(j, where);
  ManifestRecord r;
  r.id = f.String("id", true);
  if (r.id.empty()) f.Fail("id", "a non-empty string");
  if (!f.Has("files") || !j["files"].is_object()) f.Fail("files", "an object mapping roles to paths");
  for (const auto& [role, path] : j["files"].items()) {
    if (!path.is_string()) f.Fail("files." + role, "a string");
    r.files[role] = path.get<std::string>();
  }
  r.source = f.String("source");
  r.depth = f.String("depth");
  r.depth_kind = f.String("depth_kind");
  r.shard = f.String("shard");
  if (f.Has("seed") && !j["seed"].is_number_unsigned() && !j["seed"].is_number_integer()) f.Fail("seed", "an integer");
  r.seed = f.Has("seed") ? j["seed"].get<uint64_t>() : 0;
  r.pair = f.Integer<int>("pair");
  r.width = f.Integer<int>("width");
  r.height = f.Integer<int>("height");
  r.planes = f.Integer<int>("planes");
  r.objects = f.Integer<int>("objects");
  r.objects_requested = f.Integer<int>("objects_requested");
  r.fill.redraws = f.Integer<int>("motion_redraws");
  r.filler = f.String("filler");
  if (f.Has("fill_fraction")) r.fill.fill_fraction = f.Number(j["fill_fraction"], "fill_fraction");
  if (f.Has("motion_scale")) r.fill.motion_scale = f.Number(j["motion_scale"], "motion_scale");
  if (r.width < 0 || r.height < 0) f.Fail(r.width < 0 ? "width" : "height", "non-negative");
  if (f.Has("intrinsics")) {
    const Json& k = j["intrinsics"];
    if (!k.is_object()) f.Fail("intrinsics", "an object {fx, fy, cx, cy}");
    double* v[4] = {&r.intrinsics.fx, &r.intrinsics.fy, &r.intrinsics.cx, &r.intrinsics.cy};
    const char* names[4] = {"fx", "fy", "cx", "cy"};
    for (int i = 0; i < 4; ++i)
      if (k.contains(names[i])) *v[i] = f.Number(k[names[i]], std::string("intrinsics.") + names[i]);
  }
  r.motion = f.Motion(j, "");
  if (f.Has("disparity_range")) {
    double d[2];
    f.Numbers(j["disparity_range"], "disparity_range", 2, d);
    r.disparity_min = d[0];
    r.disparity_max = d[1];
  }
  if (f.Has("segments")) {
    if (!j["segments"].is_array()) f.Fail("segments", "an array");
    for (size_t i = 0; i < j["segments"].size(); ++i) {
      const Json& s = j["segments"][i];
      const std::string name = "segments[" + std::to_string(i) + "]";
      if (!s.is_object()) f.Fail(name, "an object");
      const Fields sf(s, where);
      SegmentEntry e;
      auto integer = [&](const char* k) {
        if (!s.contains(k)) return 0;
        if (!s[k].is_number_integer()) f.Fail(name + "." + k, "an integer");
        return s[k].get<int>();
      };
      e.label = integer("label");
      e.instance = integer("instance");
      e.area = integer("area");
      e.motion = f.Motion(s, name + ".");
      if (s.contains("own")) {
        if (!s["own"].is_object()) f.Fail(name + ".own", "an object {R, t}");
        e.own = f.Motion(s["own"], name + ".own.");
      }
      r.segments.push_back(e);
    }
  }
  if (f.Has("stats")) {
    const Json& s = j["stats"];
    if (!s.is_object()) f.Fail("stats", "an object");
    auto number = [&](const char* k, double* out) {
      if (s.contains(k)) *out = f.Number(s[k], std::string("stats.") + k);
    };
    number("flow_mean", &r.stats.flow_mean);
    number("flow_max", &r.stats.flow_max);
    number("occluded_fraction", &r.stats.occluded_fraction);
    number("hole_fraction", &r.stats.hole_fraction);
    number("out_of_frame_fraction", &r.out_of_frame_fraction);
  }
  for (const auto& [k, v] : j.items())
    if (!KnownFields().count(k)) r.extra[k] = v;
  return r;
}

}  // namespace fa
