#pragma once
// Everything a training run is configured with: the flags of `flowanything train`, the JSON config
// file (--config, the same names as the fields) and the config.json a run writes into its folder.
// Torch-free; the trainer itself is in the LibTorch plugin (torch/trainer.cc).
#include <cstdint>
#include <set>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

namespace fa::train {

struct ValidationSet {
  std::string kind;  // sintel | kitti | middlebury | generated (datasets/benchmarks.h)
  std::string path;
};

struct TrainOptions {
  std::string model = "raft-small";  // raft | raft-small | sea-raft-s|m|l | flowformer++ | a SEA-RAFT config .json
  std::string init;                  // checkpoint to start from (.pth / .safetensors); "" = random init
  std::string data;                  // data spec (data_spec.h)
  std::string out;                   // run folder: config.json, log.jsonl, checkpoints/, final weights
  int64_t steps = 1000;              // optimizer steps
  int batch = 6;                     // global batch (over all processes; each takes batch / world)
  int crop_h = 368, crop_w = 496;    // training crop (multiples of 8 for RAFT; SEA-RAFT pads internally)
  double lr = 1.25e-4;               // OneCycle max learning rate
  double wd = 1e-4;                  // AdamW weight decay (decoupled)
  double epsilon = 1e-8;             // AdamW eps
  double clip = 1.0;                 // global gradient-norm clip (<= 0: off)
  double gamma = 0.8;                // sequence-loss weight decay over the predictions (ApplyModelDefaults:
                                     // SEA-RAFT 0.85)
  double max_flow = 400;             // GT longer than this is left out of the loss
  int iters = 0;                     // refinement iterations per forward; 0 = the model's (RAFT 12, SEA-RAFT S/M 4, L 12)
  std::string freeze_bn = "auto";    // auto (RAFT: frozen unless training from scratch; SEA-RAFT: never) | yes | no
  uint64_t seed = 1234;              // data order, augmentation and random init
  int threads = 0;                   // LibTorch intra-op threads (0 = all cores / processes)
  int workers = 2;                   // data-loading threads
  std::string device = "cpu";        // cpu | cuda | cuda:N | auto (nets/flow_net.h ResolveDevice); data-parallel
                                     // runs on CUDA take cuda:LOCAL_RANK for "cuda" and "auto". On resume ""
                                     // keeps the run's own
  std::string precision = "fp32";    // fp32 | bf16 (autocast, CPU or CUDA) | fp16 (autocast + loss scaler, CUDA only)
  bool augment = true;               // false: centre crops only (--no-augment)
  int64_t checkpoint_every = 1000;   // steps between checkpoints (and at the end)
  int keep_checkpoints = 2;          // newest checkpoints kept (>= 1)
  int64_t val_every = 0;             // steps between validations (0 = only at the end when --val)
  std::vector<ValidationSet> val;    // validation folders ("KIND:PATH")
  int val_max_pairs = 0;             // > 0: at most this many pairs per validation set
  int val_iters = 0;                 // iterations at validation; 0 = the official protocol's (RAFT: sintel 32,
                                     // others 24; SEA-RAFT: its config's, 4 or 12), at full resolution
  int64_t log_every = 1;             // steps between train lines of log.jsonl
  bool resume = false;               // continue the run in `out` from its newest checkpoint

  // Every field in range; throws fa::OptionError(field, ...). Touches no file.
  void Check() const;
};

// The training settings that come with the model, for the fields the user did not set. `given`
// names the fields (TrainOptions' JSON names: "gamma", "crop", ...) set by --config or a flag;
// they are kept, so that flags and the config file win.
// - A SEA-RAFT config .json (the official config/train/*.json, also config/eval/*.json): its gamma,
//   lr, wdecay (wd), image_size (crop), batch_size (batch), num_steps (steps), iters, clip and
//   epsilon, where the file has them (null = absent). Other keys are the architecture's or unused.
// - sea-raft-s|m|l: gamma 0.85, as their configs (config/eval/spring-*.json) and every SEA-RAFT
//   stage but the chairs one.
// - flowformer++: its configs/things.py stage (crop 432x960, batch 6, AdamW lr 1.25e-4, wd 1e-4,
//   eps 1e-8, clip 1, gamma 0.8, max_flow 400; OneCycle linear as for RAFT). Its Sintel and KITTI
//   stages are flags on top (docs/training.md).
// - raft, raft-small: nothing (the struct's defaults are RAFT's train.py defaults).
// Returns what it set, for the user ("gamma 0.85, lr 0.0001, crop 432x960"), or "". Throws
// fa::Error naming the file when it cannot be read, is not a JSON object, or a field has the wrong type.
std::string ApplyModelDefaults(const std::set<std::string>& given, TrainOptions* o);
// True for the SEA-RAFT models: sea-raft-s|m|l (any case, '_' for '-') and config .json files.
bool IsSeaRaftModel(const std::string& model);
// True for flowformer++ (also flowformerpp, flowformer-pp; any case).
bool IsFlowFormerModel(const std::string& model);

// One row per scalar field of TrainOptions: its JSON name (the flag is the name with '-' for '_'),
// its help text and the member. This one table drives ToJson / FromJson, the flags of `train` and
// which flags override --config (cli/train_command.cc). Fields with their own syntax are not in it:
// crop ([H, W]; the flag "H,W"), val (a list of "KIND:PATH"), augment (the flag --no-augment) and
// resume (a flag only, never in a config).
struct TrainField {
  using Member = std::variant<std::string TrainOptions::*, int TrainOptions::*, int64_t TrainOptions::*,
                              uint64_t TrainOptions::*, double TrainOptions::*>;
  const char* name;
  const char* help;
  Member member;
};
const std::vector<TrainField>& TrainFields();

nlohmann::json ToJson(const TrainOptions& o);
// Fields absent from `j` keep the value already in *o; an unknown field or a field of the wrong
// type is fa::OptionError naming it ("config: unknown field 'lrr'").
void FromJson(const nlohmann::json& j, TrainOptions* o);
// "sintel:/data/Sintel" -> {sintel, /data/Sintel}; a bare path is a generated dataset.
ValidationSet ParseValidationSet(const std::string& text);

}  // namespace fa::train
