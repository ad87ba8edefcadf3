#pragma once
// The files of a training run folder and their records, one owner for the format: the trainer
// (torch/trainer.cc) writes them, `flowanything plot` (report/training_curves) and --resume read
// them.
//
//   RUN/config.json            the TrainOptions of the run (train_options.h ToJson)
//   RUN/log.jsonl              one TrainLogLine or ValLogLine per line
//   RUN/initial.pth            the weights the run started from
//   RUN/checkpoints/step_NNNNNNNN/{weights.pth, optimizer.pth, state.json (a CheckpointState)}
//   RUN/final.pth              the weights after the last step
//
// Numbers the trainer could not compute (NaN) are written as null; reading, a missing or null field
// is NaN (doubles) and an error only for the fields a record cannot be without (kind, step).
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace fa::train {

std::string RunConfigPath(const std::string& run_dir);            // RUN/config.json
std::string RunLogPath(const std::string& run_dir);               // RUN/log.jsonl
std::string RunCheckpointDir(const std::string& run_dir);         // RUN/checkpoints
std::string RunInitialWeightsPath(const std::string& run_dir);    // RUN/initial.pth
std::string RunFinalWeightsPath(const std::string& run_dir);      // RUN/final.pth
std::string CheckpointName(int64_t step);                         // step_00001000

// A field of a log record that plot draws: its JSON name and where it lives in the record.
template <typename Record>
struct LogField {
  const char* name;
  double Record::*member;
};

// {"kind":"train", ...}: one optimizer step (the figures averaged over the data-parallel ranks).
struct TrainLogLine {
  int64_t step = 0;            // optimizer steps done
  double loss = NAN;           // sequence loss
  double epe = NAN;            // end-point error of the last iteration (px) over valid pixels
  double px1 = NAN, px3 = NAN, px5 = NAN;  // fractions of valid pixels within 1 / 3 / 5 px
  double lr = NAN;             // learning rate of the step
  double grad_norm = NAN;      // gradient norm before clipping
  double s_per_step = NAN;     // wall seconds of the step, data wait included
  double samples_per_s = NAN;  // batch / s_per_step
  double skipped = NAN;        // samples skipped (unreadable) since the run began; written as an integer
  double time = NAN;           // wall seconds since this process started the loop
  bool update_skipped = false; // a non-finite loss or gradient: no optimizer update

  // The numeric fields but step, with their JSON names (what plot draws).
  static const std::vector<LogField<TrainLogLine>>& Fields();
  nlohmann::json ToJson() const;
  // Throws std::invalid_argument when `j` is not a train record (kind, a numeric step).
  static TrainLogLine FromJson(const nlohmann::json& j);
};

// {"kind":"val", ...}: one validation of one set.
struct ValLogLine {
  int64_t step = 0;
  std::string set;             // "KIND:PATH" ("val" when absent)
  double epe = NAN;            // EPE (px): pooled over pixels (sintel, generated) or per image (kitti)
  double px1 = NAN, px3 = NAN, px5 = NAN;
  double fl = NAN;             // Fl-all (%)
  double pairs = NAN;          // pairs scored; written as an integer
  double iters = NAN;          // refinement iterations used; written as an integer

  static const std::vector<LogField<ValLogLine>>& Fields();
  nlohmann::json ToJson() const;
  static ValLogLine FromJson(const nlohmann::json& j);
};

// "train", "val", or nothing (not an object, no string kind, no numeric step).
std::optional<std::string> LogLineKind(const nlohmann::json& j);

// RUN/checkpoints/step_N/state.json.
struct CheckpointState {
  static constexpr int kFormat = 1;
  int64_t step = 0;            // optimizer steps done
  std::string model;           // the model of the run
  double lr_next = 0;          // the learning rate of the next step
  int64_t schedule_total = 0;  // OneCycle length (steps + 100, as the official fetch_optimizer)
  int64_t samples_seen = 0;    // step * batch: the data position
  int64_t skipped = 0;         // samples skipped so far
  int world_size = 1;          // processes of the run when it was written
  // --precision fp16 only (0 otherwise, and not written): the loss scaler's scale and its count
  // of finite steps since the last change (nets/training.h LossScaler).
  double loss_scale = 0;
  int64_t loss_scale_growth = 0;

  nlohmann::json ToJson() const;
  // Throws std::invalid_argument when `j` is not a state of this format.
  static CheckpointState FromJson(const nlohmann::json& j);
};

}  // namespace fa::train
