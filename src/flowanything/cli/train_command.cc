// `flowanything train`: trains or fine-tunes RAFT / SEA-RAFT on generated datasets and the standard
// benchmarks (docs/training.md). Flags and --config fill one TrainOptions; the run itself is in the
// LibTorch plugin (torch/trainer.cc), opened only here.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <set>
#include <variant>

#include "flowanything/cli/cli.h"
#include "flowanything/cli/commands.h"
#include "flowanything/cli/stop_signal.h"
#include "flowanything/io/file.h"
#include "flowanything/train/train_callbacks.h"
#include "flowanything/train/train_options.h"
#include "flowanything/train/run_training.h"
#include "flowanything/util/error.h"
#include "flowanything/util/progress.h"

namespace fa {
namespace {

struct TrainArgs {
  train::TrainOptions o;
  std::string config, crop;
  std::vector<std::string> val;
  bool no_augment = false, quiet = false;
};

// Defaults < the model's training fields (a SEA-RAFT config .json; ApplyModelDefaults) < --config FILE
// < flags given on the command line. *model_note: what the model set, for the user.
train::TrainOptions Resolve(TrainArgs& a, CLI::App& c, std::string* model_note) {
  train::TrainOptions o;
  std::set<std::string> given_fields;  // set by --config or a flag (TrainOptions' JSON names)
  if (!a.config.empty()) {
    const auto bytes = ReadFileBytes(a.config, 1 << 20);
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(bytes.begin(), bytes.end());
    } catch (const nlohmann::json::exception& ex) {
      throw FileError(a.config, std::string("is not valid JSON: ") + ex.what());
    }
    try {
      train::FromJson(j, &o);
    } catch (const OptionError& ex) {
      throw FileError(a.config, ex.rest().substr(2));
    }
    for (auto it = j.begin(); it != j.end(); ++it) given_fields.insert(it.key());
  }
  for (const CLI::Option* opt : c.get_options())  // "--max-flow" -> "max_flow"
    if (opt->count() > 0 && !opt->get_lnames().empty()) {
      std::string n = opt->get_lnames()[0];
      std::replace(n.begin(), n.end(), '-', '_');
      given_fields.insert(n);
    }
  auto given = [&](const std::string& flag) { return c.count(flag) > 0; };
  for (const train::TrainField& field : train::TrainFields())  // flags win over --config
    if (given(FlagForField(field.name))) std::visit([&](auto m) { o.*m = a.o.*m; }, field.member);
  if (a.no_augment) o.augment = false;
  o.resume = a.o.resume;
  if (given("--crop")) {
    const size_t comma = a.crop.find(',');
    try {
      size_t n1 = 0, n2 = 0;
      if (comma == std::string::npos) throw std::invalid_argument("");
      o.crop_h = std::stoi(a.crop.substr(0, comma), &n1);
      o.crop_w = std::stoi(a.crop.substr(comma + 1), &n2);
      if (n1 != comma || n2 != a.crop.size() - comma - 1) throw std::invalid_argument("");
    } catch (const std::exception&) {
      throw OptionError("crop", ": '" + a.crop + "' is not H,W (e.g. 368,496)");
    }
  }
  if (given("--val")) {
    o.val.clear();
    for (const auto& v : a.val) o.val.push_back(train::ParseValidationSet(v));
  }
  if (!o.resume) *model_note = train::ApplyModelDefaults(given_fields, &o);  // on resume config.json decides
  return o;
}

int RunTrain(TrainArgs& a, CLI::App& c) {
  std::string model_note;
  train::TrainOptions o = Resolve(a, c, &model_note);
  if (!model_note.empty() && !a.quiet)
    std::fprintf(stderr, "flowanything: --model %s sets %s (flags and --config win)\n", o.model.c_str(), model_note.c_str());
  if (o.out.empty()) throw OptionError("out", ": give the run folder (--out RUN_DIR)");
  if (o.resume && !a.quiet) {  // the run's own config.json decides; say which flags that overrides
    std::string ignored;
    for (const CLI::Option* opt : c.get_options())
      if (opt->count() > 0 && !opt->get_lnames().empty()) {
        const std::string& n = opt->get_lnames()[0];
        if (n != "out" && n != "resume" && n != "threads" && n != "workers" && n != "device" && n != "quiet" && n != "help")
          ignored += (ignored.empty() ? "--" : ", --") + n;
      }
    if (!ignored.empty())
      std::fprintf(stderr, "flowanything: --resume uses %s/config.json; ignored: %s\n", o.out.c_str(), ignored.c_str());
  }
  if (o.resume && !c.count("--device")) o.device.clear();  // the run's own device, unless --device says
  if (!o.resume) o.Check();  // on resume the run folder's config.json is checked instead
  std::string why;
  if (!train::TrainingAvailable(&why)) throw Error("train needs the LibTorch plugin: " + why);
  InstallStopHandlers();
  std::unique_ptr<ProgressBar> bar;
  train::TrainCallbacks cb;
  cb.stop_requested = StopRequested;
  cb.info = [&](const std::string& s) {
    if (!a.quiet) std::fprintf(stderr, "flowanything: %s\n", s.c_str());
  };
  cb.on_step = [&](const train::TrainProgress& p) {
    if (!bar) {
      bar = std::make_unique<ProgressBar>(p.total - p.first_step, "steps", a.quiet);
    }
    bar->Add();
  };
  const train::TrainResult result = train::RunTraining(o, cb);
  if (bar) bar->Finish();
  if (result.stopped) {
    std::fprintf(stderr, "flowanything: stopped at step %lld (checkpoint written); continue with --resume --out %s\n",
                 static_cast<long long>(result.steps_done), o.out.c_str());
    return 130;
  }
  if (!a.quiet)
    std::fprintf(stderr, "flowanything: %lld steps done; weights %s\n", static_cast<long long>(result.steps_done),
                 result.final_weights.c_str());
  return 0;
}

}  // namespace

std::function<int()> AddTrainCommand(CLI::App& app) {
  auto args = std::make_shared<TrainArgs>();
  TrainArgs& a = *args;
  train::TrainOptions& o = a.o;
  CLI::App* c = app.add_subcommand(
      "train",
      "Train or fine-tune RAFT / SEA-RAFT (the official losses, AdamW + OneCycle, clipping, augmentation) on generated\n"
      "datasets and the standard benchmarks; checkpoints, --resume, validation, log.jsonl (see `plot`), and data-parallel\n"
      "runs over several processes or machines (torchrun / Slurm variables). docs/training.md has every flag and recipes.");
  for (const train::TrainField& field : train::TrainFields())
    std::visit([&](auto m) { c->add_option(FlagForField(field.name), o.*m, field.help)->capture_default_str(); }, field.member);
  c->add_option("--config", a.config, "JSON file with the same fields (model, data, steps, batch, crop: [H, W], lr, wd, ...); flags win");
  c->add_flag("--resume", o.resume, "Continue the run in --out from its newest checkpoint (its config.json is used)");
  c->add_option("--crop", a.crop, "Training crop H,W (>= 128; multiples of 8 for RAFT; default 368,496, a SEA-RAFT config's image_size)");
  c->add_option("--val", a.val, "Validation folder KIND:PATH (sintel, kitti, middlebury, generated); repeatable");
  c->add_flag("--no-augment", a.no_augment, "No augmentation (centre crops only), for checks");
  c->add_flag("--quiet,-q", a.quiet, "No progress bar or messages");
  return [args, c] { return RunTrain(*args, *c); };
}

}  // namespace fa
