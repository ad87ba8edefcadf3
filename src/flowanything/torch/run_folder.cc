#include "flowanything/torch/run_folder.h"

#include <torch/torch.h>

#include <algorithm>
#include <filesystem>
#include <set>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/io/file.h"
#include "flowanything/nets/checkpoint.h"
#include "flowanything/nets/flow_net.h"
#include "flowanything/nets/training.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

namespace fs = std::filesystem;

// Writes a weights file under a temporary name, then renames it into place. The temporary is
// NAME.partial.pth, not io/file.h's NAME.partial: SaveWeights picks the format by extension, and
// the .pth zip records its file's stem as the archive name, so the bytes of initial.pth and
// final.pth depend on this name (kept as it was).
void SaveWeightsAtomically(nets::FlowNet& net, const std::string& path) {
  const std::string tmp = PartialPath(path) + ".pth";
  nets::SaveWeights(net, tmp);
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw FileError(path, "cannot write (" + ec.message() + ")");
}

std::vector<std::string> UniqueParameterNames(const nets::FlowNet& net) {
  std::vector<std::string> names;
  std::set<const void*> seen;
  for (const auto& item : net.named_parameters())
    if (seen.insert(item.value().unsafeGetTensorImpl()).second) names.push_back(item.key());
  return names;
}

}  // namespace

std::vector<CheckpointRef> ListCheckpoints(const std::string& checkpoint_dir) {
  std::vector<CheckpointRef> out;
  std::error_code ec;
  if (!fs::is_directory(checkpoint_dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(checkpoint_dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("step_", 0) != 0 || name.find('.') != std::string::npos) continue;
    if (!fs::exists(e.path() / "state.json", ec)) continue;
    try {
      out.push_back({std::stoll(name.substr(5)), e.path().string()});
    } catch (...) {
    }
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.step < b.step; });
  return out;
}

RunFolder::RunFolder(const std::string& dir, bool resume) : dir_(dir) {
  const std::string ckpt_dir = train::RunCheckpointDir(dir);
  std::error_code ec;
  if (!resume && (fs::exists(train::RunLogPath(dir), ec) || !ListCheckpoints(ckpt_dir).empty()))
    throw FileError(dir, "already holds a training run (" + FieldRef("resume") + " continues it; or choose another " + FieldRef("out") + ")");
  fs::create_directories(ckpt_dir, ec);
  if (!fs::is_directory(ckpt_dir, ec)) throw FileError(dir, "cannot create the run folder");
  lock_.emplace(dir, "flowanything train");
  for (const auto& e : fs::directory_iterator(ckpt_dir, ec))  // debris of a kill while writing
    if (IsPartialName(e.path().filename().string())) fs::remove_all(e.path(), ec);
  // ...and the run files' own temporaries, by their exact names: --out may hold other files.
  for (const std::string& tmp : {PartialPath(train::RunConfigPath(dir)), PartialPath(train::RunInitialWeightsPath(dir)) + ".pth",
                                 PartialPath(train::RunFinalWeightsPath(dir)) + ".pth"})
    fs::remove(tmp, ec);
}

void RunFolder::WriteConfig(const train::TrainOptions& o) const {
  WriteFileAtomically(train::RunConfigPath(dir_), ToJson(o).dump(2) + "\n");
}

void RunFolder::WriteInitialWeights(nets::FlowNet& net) const {
  SaveWeightsAtomically(net, train::RunInitialWeightsPath(dir_));
}

std::string RunFolder::WriteFinalWeights(nets::FlowNet& net) const {
  const std::string path = train::RunFinalWeightsPath(dir_);
  SaveWeightsAtomically(net, path);
  return path;
}

std::vector<nlohmann::json> RunFolder::LogUpTo(int64_t step) const {
  std::vector<nlohmann::json> keep;
  std::error_code ec;
  if (fs::exists(train::RunLogPath(dir_), ec))
    for (const auto& l : ReadJsonLines(train::RunLogPath(dir_), JsonLinesMode::kLenient))
      if (l.value.value("step", int64_t{0}) <= step) keep.push_back(l.value);
  return keep;
}

void RunFolder::WriteCheckpoint(const train::CheckpointState& state, nets::FlowNet& net, const nets::AdamW& opt,
                                int keep) const {
  const fs::path dir = train::RunCheckpointDir(dir_);
  const fs::path final_dir = dir / train::CheckpointName(state.step);
  AtomicFile guard(final_dir.string());
  const fs::path tmp = guard.temp_path();
  std::error_code ec;
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (ec) throw FileError(tmp.string(), "cannot create the checkpoint folder (" + ec.message() + ")");
  try {
    nets::SaveWeights(net, (tmp / "weights.pth").string());
    nets::StateDict sd;
    const std::vector<std::string> names = UniqueParameterNames(net);
    for (size_t i = 0; i < names.size(); ++i) {
      const auto& s = opt.state()[i];
      if (!s.exp_avg.defined()) continue;
      sd.entries.push_back({"exp_avg." + names[i], s.exp_avg});
      sd.entries.push_back({"exp_avg_sq." + names[i], s.exp_avg_sq});
      sd.entries.push_back({"step." + names[i], torch::tensor(s.step, torch::kLong)});
    }
    nets::WritePth(sd, (tmp / "optimizer.pth").string());
    WriteFileAtomically((tmp / "state.json").string(), state.ToJson().dump(2) + "\n");
  } catch (const std::exception& ex) {  // the guard removes the folder
    throw Error("writing checkpoint " + final_dir.string() + ": " + FirstLine(ex.what()));
  }
  fs::remove_all(final_dir, ec);
  guard.Commit();
  const auto cps = ListCheckpoints(dir.string());
  for (size_t i = 0; i + static_cast<size_t>(keep) < cps.size(); ++i) fs::remove_all(cps[i].dir, ec);
}

train::CheckpointState ReadCheckpoint(const CheckpointRef& c, nets::FlowNet& net, nets::AdamW& opt) {
  const std::string state_path = (fs::path(c.dir) / "state.json").string();
  train::CheckpointState state;
  try {
    const auto bytes = ReadFileBytes(state_path, 1 << 20);
    state = train::CheckpointState::FromJson(nlohmann::json::parse(bytes.begin(), bytes.end()));
  } catch (const nlohmann::json::exception& ex) {
    throw FileError(state_path, std::string("is not valid JSON: ") + ex.what());
  } catch (const std::invalid_argument& ex) {
    throw FileError(state_path, ex.what());
  }
  try {
    nets::LoadWeights(net, (fs::path(c.dir) / "weights.pth").string());
    const nets::StateDict sd = nets::ReadPth((fs::path(c.dir) / "optimizer.pth").string());
    const std::vector<std::string> names = UniqueParameterNames(net);
    std::vector<nets::AdamW::ParamState> st(names.size());
    for (size_t i = 0; i < names.size(); ++i) {
      const torch::Tensor* m = sd.Find("exp_avg." + names[i]);
      const torch::Tensor* v = sd.Find("exp_avg_sq." + names[i]);
      const torch::Tensor* k = sd.Find("step." + names[i]);
      if (!m && !v && !k) continue;
      if (!m || !v || !k) throw Error("optimizer state of " + names[i] + " is incomplete");
      st[i] = {m->clone(), v->clone(), k->item<int64_t>()};
    }
    opt.SetState(std::move(st));
  } catch (const Error&) {
    throw;
  } catch (const std::exception& ex) {
    throw Error("checkpoint " + c.dir + ": " + FirstLine(ex.what()));
  }
  return state;
}

}  // namespace fa
