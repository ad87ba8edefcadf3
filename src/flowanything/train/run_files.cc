#include "flowanything/train/run_files.h"

#include <cinttypes>
#include <cstdio>
#include <stdexcept>

namespace fa::train {

std::string RunConfigPath(const std::string& run_dir) { return run_dir + "/config.json"; }
std::string RunLogPath(const std::string& run_dir) { return run_dir + "/log.jsonl"; }
std::string RunCheckpointDir(const std::string& run_dir) { return run_dir + "/checkpoints"; }
std::string RunInitialWeightsPath(const std::string& run_dir) { return run_dir + "/initial.pth"; }
std::string RunFinalWeightsPath(const std::string& run_dir) { return run_dir + "/final.pth"; }

std::string CheckpointName(int64_t step) {
  char b[40];
  std::snprintf(b, sizeof b, "step_%08" PRId64, step);
  return b;
}

namespace {

// A number, or NaN when absent or not a number (null: a NaN the writer could not write).
double Number(const nlohmann::json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : NAN;
}

// NaN stays a double (nlohmann writes it as null); a finite value is written as an integer.
nlohmann::json Integer(double v) {
  if (!std::isfinite(v)) return v;
  return static_cast<int64_t>(v);
}

template <typename Record>
void ReadFields(const nlohmann::json& j, Record* r) {
  for (const LogField<Record>& f : Record::Fields()) r->*f.member = Number(j, f.name);
}

}  // namespace

std::optional<std::string> LogLineKind(const nlohmann::json& j) {
  if (!j.is_object()) return std::nullopt;
  const auto kind = j.find("kind"), step = j.find("step");
  if (kind == j.end() || !kind->is_string() || step == j.end() || !step->is_number()) return std::nullopt;
  const double v = step->get<double>();  // a step, or nothing: NaN, inf and absurd values are not
  if (!std::isfinite(v) || std::abs(v) > 9e15) return std::nullopt;
  return kind->get<std::string>();
}

const std::vector<LogField<TrainLogLine>>& TrainLogLine::Fields() {
  static const std::vector<LogField<TrainLogLine>> f = {
      {"loss", &TrainLogLine::loss},         {"epe", &TrainLogLine::epe},
      {"1px", &TrainLogLine::px1},           {"3px", &TrainLogLine::px3},
      {"5px", &TrainLogLine::px5},           {"lr", &TrainLogLine::lr},
      {"grad_norm", &TrainLogLine::grad_norm}, {"s_per_step", &TrainLogLine::s_per_step},
      {"samples_per_s", &TrainLogLine::samples_per_s}, {"skipped", &TrainLogLine::skipped},
      {"time", &TrainLogLine::time}};
  return f;
}

nlohmann::json TrainLogLine::ToJson() const {
  nlohmann::json j = {{"kind", "train"}, {"step", step}};
  for (const auto& f : Fields()) j[f.name] = this->*f.member;
  j["skipped"] = Integer(skipped);
  if (update_skipped) j["update_skipped"] = true;
  return j;
}

TrainLogLine TrainLogLine::FromJson(const nlohmann::json& j) {
  if (LogLineKind(j) != "train") throw std::invalid_argument("not a train line of log.jsonl");
  TrainLogLine r;
  r.step = static_cast<int64_t>(j["step"].get<double>());
  ReadFields(j, &r);
  const auto skipped = j.find("update_skipped");
  r.update_skipped = skipped != j.end() && skipped->is_boolean() && skipped->get<bool>();
  return r;
}

const std::vector<LogField<ValLogLine>>& ValLogLine::Fields() {
  static const std::vector<LogField<ValLogLine>> f = {
      {"epe", &ValLogLine::epe}, {"1px", &ValLogLine::px1},     {"3px", &ValLogLine::px3},
      {"5px", &ValLogLine::px5}, {"fl", &ValLogLine::fl},       {"pairs", &ValLogLine::pairs},
      {"iters", &ValLogLine::iters}};
  return f;
}

nlohmann::json ValLogLine::ToJson() const {
  nlohmann::json j = {{"kind", "val"}, {"step", step}, {"set", set}};
  for (const auto& f : Fields()) j[f.name] = this->*f.member;
  j["pairs"] = Integer(pairs);
  j["iters"] = Integer(iters);
  return j;
}

ValLogLine ValLogLine::FromJson(const nlohmann::json& j) {
  if (LogLineKind(j) != "val") throw std::invalid_argument("not a val line of log.jsonl");
  ValLogLine r;
  r.step = static_cast<int64_t>(j["step"].get<double>());
  const auto set = j.find("set");
  r.set = set != j.end() && set->is_string() ? set->get<std::string>() : "val";
  ReadFields(j, &r);
  return r;
}

nlohmann::json CheckpointState::ToJson() const {
  nlohmann::json j = {{"format", kFormat},
          {"step", step},
          {"model", model},
          {"lr_next", lr_next},
          {"schedule_total", schedule_total},
          {"samples_seen", samples_seen},
          {"skipped", skipped},
          {"world_size", world_size},
          {"rng", "counter-based: sample k of the run is drawn and augmented from (seed, k); "
                  "the data position is step * batch"}};
  if (loss_scale > 0) {
    j["loss_scale"] = loss_scale;
    j["loss_scale_growth"] = loss_scale_growth;
  }
  return j;
}

CheckpointState CheckpointState::FromJson(const nlohmann::json& j) {
  if (!j.is_object() || j.value("format", 0) != kFormat || !j.contains("step") || !j["step"].is_number_integer())
    throw std::invalid_argument("is not a checkpoint state of this version");
  CheckpointState s;
  s.step = j["step"].get<int64_t>();
  s.model = j.value("model", std::string());
  s.lr_next = j.value("lr_next", 0.0);
  s.schedule_total = j.value("schedule_total", int64_t{0});
  s.samples_seen = j.value("samples_seen", int64_t{0});
  s.skipped = j.value("skipped", int64_t{0});
  s.world_size = j.value("world_size", 1);
  s.loss_scale = j.value("loss_scale", 0.0);
  s.loss_scale_growth = j.value("loss_scale_growth", int64_t{0});
  return s;
}

}  // namespace fa::train
