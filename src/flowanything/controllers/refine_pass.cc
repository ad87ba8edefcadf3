#include "flowanything/controllers/refine_pass.h"

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <vector>


#include "flowanything/dataset/dataset_reader.h"
#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/layout.h"
#include "flowanything/dataset/manifest.h"
#include "flowanything/dataset/manifest_record.h"
#include "flowanything/io/file.h"
#include "flowanything/io/file_ref.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/image_codec.h"
#include "flowanything/io/image_io.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/util/dir_lock.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

std::string ShellQuote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string Replace(std::string s, const std::string& key, const std::string& value) {
  for (size_t p = s.find(key); p != std::string::npos; p = s.find(key, p + value.size())) s.replace(p, key.size(), value);
  return s;
}

void RunShell(const std::string& cmd, const std::string& what) {
  const int status = std::system(cmd.c_str());
  if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw Error("the inpaint command failed for " + what + " (exit status " +
                std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + "): " + cmd);
}

struct Job {
  std::string id;
  FileRef img2_ref, hole_ref;  // files, or members of the sample's webdataset tar
  cv::Mat3b img2;
  cv::Mat1b hole;
  std::string image, mask, out;  // exchange files
};

// The webdataset tar being refined: its samples' refined img2 go in when the pass moves on to the
// next tar (or ends), in one rewrite of the tar, and only then are their ids recorded.
struct OpenShard {
  std::string name;                                              // the manifest's "shard" ("" = none open)
  std::string path;                                              // the tar
  std::map<std::string, TarMember> index;                        // its members
  std::map<std::string, std::vector<unsigned char>> refined;     // member -> refined img2 PNG
  std::vector<std::string> ids;                                  // the refined samples, in order
};

}  // namespace

void RefinePassOptions::Check() const {
  if (command.empty() == !model) throw OptionError("inpaint_command", ": give exactly one of a command and an inpainting model");
  if (!command.empty()) {
    const bool list = command.find("{list}") != std::string::npos;
    if (!list && (command.find("{image}") == std::string::npos || command.find("{mask}") == std::string::npos ||
                  command.find("{out}") == std::string::npos))
      throw OptionError("inpaint_command", ": needs {image}, {mask} and {out} (or {list} for batches), got '" + command + "'");
  }
  if (batch < 1) throw OptionError("batch", ": must be at least 1");
  if (exchange_ext != "png" && exchange_ext != "ppm") throw OptionError("exchange_format", ": png or ppm");
}

std::string RefineRecordPath(const std::string& dataset) { return dataset + "/inpaint-done.txt"; }

namespace {

// The ids in the pass's record, complete lines only: a line cut short by a kill does not count and
// is dropped from the file, so that appends start on a fresh line.
std::set<std::string> ReadDoneIds(const std::string& record_path) {
  std::set<std::string> done;
  if (!fs::exists(record_path)) return done;
  std::string line;
  for (unsigned char c : ReadFileBytes(record_path)) {
    if (c == '\n') {
      if (!line.empty()) done.insert(line);
      line.clear();
    } else {
      line.push_back(static_cast<char>(c));
    }
  }
  if (!line.empty()) {
    std::string kept;
    for (const std::string& d : done) kept += d + "\n";
    WriteFileBytes(record_path, kept.data(), kept.size());
  }
  return done;
}

// One pass over a dataset: samples are prepared in manifest order, sent to the model or the
// command (singly or in batches), and each refined img2 is written back: a file atomically, or a
// tar member with the rest of its tar (CloseShard). Every finished id goes into the record.
class RefineRun {
 public:
  RefineRun(const std::string& dataset, const RefinePassOptions& o)
      : dataset_(dataset), o_(o), manifest_(dataset + "/" + ManifestFileName("")), work_(dataset + "/.inpaint-work"),
        img_ext_("." + o.exchange_ext), mask_ext_(o.exchange_ext == "ppm" ? ".pgm" : ".png"),
        batched_(o.command.find("{list}") != std::string::npos) {}
  ~RefineRun() {
    if (record_) std::fclose(record_);
  }

  RefineSummary Run() {
    if (!fs::exists(manifest_))
      throw FileError(manifest_, "missing: not a generated dataset (sharded runs: flowanything merge first)");
    const DirLock lock(dataset_);  // one pass (or generate run) at a time in a folder
    // Leniently, as a resumed generate run reads it: a last line cut short by a kill is not a sample.
    const std::vector<ManifestRecord> records = ReadManifestRecords(manifest_, JsonLinesMode::kLenient);
    const std::string record_path = RefineRecordPath(dataset_);
    const std::set<std::string> done = ReadDoneIds(record_path);
    std::error_code ec;
    fs::remove_all(work_, ec);  // leftovers of a killed run (exchange files, half-written images)
    fs::create_directories(work_);
    record_ = std::fopen(record_path.c_str(), "ab");
    if (!record_) throw FileError(record_path, "cannot write");
    for (const ManifestRecord& r : records) {
      if (o_.limit >= 0 && summary_.refined + static_cast<long>(jobs_.size()) >= o_.limit) break;
      if (r.shard != shard_.name) OpenTar(r);
      if (done.count(r.id)) {
        ++summary_.skipped;
        continue;
      }
      Submit(r);
    }
    RunBatch();
    CloseShard();
    fs::remove_all(work_, ec);
    return summary_;
  }

 private:
  void Record(const std::string& id) {
    std::fprintf(record_, "%s\n", id.c_str());
    std::fflush(record_);
  }

  // webdataset: the samples of the tar before are finished first.
  void OpenTar(const ManifestRecord& r) {
    RunBatch();
    CloseShard();
    if (r.shard.empty()) return;
    shard_.name = r.shard;
    shard_.path = ResolveInside(dataset_, r.shard, manifest_ + " (" + r.id + ")");
    shard_.index = IndexTar(shard_.path);
  }

  // The open tar's refined members go in (one atomic rewrite), then their ids into the record: a
  // kill before the rename leaves the tar as it was, and those samples are redone.
  void CloseShard() {
    if (!shard_.refined.empty()) ReplaceTarMembers(shard_.path, shard_.refined);
    for (const std::string& id : shard_.ids) Record(id);
    shard_ = OpenShard{};
  }

  // A file of the dataset, or a member of the sample's tar, read in place.
  FileRef Ref(const std::string& rel, const std::string& id) const {
    if (shard_.name.empty()) return FileRef::File(ResolveInside(dataset_, rel, manifest_ + " (" + id + ")"));
    const auto m = shard_.index.find(rel);
    if (m == shard_.index.end()) throw FileError(shard_.path, "has no member " + rel + " (sample " + id + ")");
    return FileRef::Member(shard_.path, m->second);
  }

  // Reads the sample, and fills it with the model at once or queues it for the command.
  void Submit(const ManifestRecord& r) {
    const auto img2 = r.files.find("img2"), hole = r.files.find("hole");
    if (img2 == r.files.end() || hole == r.files.end())
      throw FileError(manifest_, "sample " + r.id + " lists no img2 or hole file");
    Job j;
    j.id = r.id;
    j.img2_ref = Ref(img2->second, r.id);
    j.hole_ref = Ref(hole->second, r.id);
    j.img2 = ReadPhotoRef(j.img2_ref);
    const cv::Mat1b h = ReadMaskRef(j.hole_ref);
    if (h.size() != j.img2.size()) throw FileError(j.hole_ref.Describe(), "fill mask and img2 sizes differ");
    j.hole = h != 0;
    if (cv::countNonZero(j.hole) == 0) {
      ++summary_.empty;
      Record(r.id);
      return;
    }
    cv::Mat3b input = j.img2.clone();
    input.setTo(cv::Scalar(0, 0, 0), j.hole);  // the inpainter never sees earlier fills
    if (o_.model) {
      Finish(j, o_.model->Fill(input, j.hole / 255, cv::Mat1f(input.size(), 0.f)));
      return;
    }
    std::string stem = r.id;
    for (char& c : stem)
      if (c == '/') c = '_';
    j.image = work_ + "/" + stem + ".image" + img_ext_;
    j.mask = work_ + "/" + stem + ".mask" + mask_ext_;
    j.out = work_ + "/" + stem + ".out" + img_ext_;
    auto encode = [](const cv::Mat& m, const std::string& ext) { return ext == ".png" ? EncodePng(m) : EncodeWithPlugin(m, ext); };
    WriteFileBytes(j.image, encode(input, img_ext_));
    WriteFileBytes(j.mask, encode(j.hole, mask_ext_));
    jobs_.push_back(std::move(j));
    if (!batched_ || static_cast<int>(jobs_.size()) >= o_.batch) RunBatch();
  }

  // Runs the command on the queued samples (one call per sample, or one for the batch's list).
  void RunBatch() {
    if (jobs_.empty()) return;
    if (batched_) {
      const std::string list = work_ + "/batch.txt";
      std::string text;
      for (const Job& j : jobs_) text += j.image + "\t" + j.mask + "\t" + j.out + "\n";
      WriteFileBytes(list, text.data(), text.size());
      RunShell(Replace(o_.command, "{list}", ShellQuote(list)), "the batch from sample " + jobs_.front().id);
    }
    std::error_code ec;
    for (Job& j : jobs_) {
      if (!batched_)
        RunShell(Replace(Replace(Replace(o_.command, "{image}", ShellQuote(j.image)), "{mask}", ShellQuote(j.mask)), "{out}",
                         ShellQuote(j.out)),
                 "sample " + j.id);
      if (!fs::exists(j.out)) throw Error("the inpaint command wrote no " + j.out + " for sample " + j.id);
      Finish(j, ReadPhoto(j.out));
      fs::remove(j.image, ec);
      fs::remove(j.mask, ec);
      fs::remove(j.out, ec);
    }
    jobs_.clear();
  }

  // Only fill pixels change; a file is replaced at once, a tar member with its tar.
  void Finish(Job& j, const cv::Mat3b& result) {
    if (result.size() != j.img2.size())
      throw Error("inpaint: result for sample " + j.id + " is " + std::to_string(result.cols) + "x" +
                  std::to_string(result.rows) + ", img2 is " + std::to_string(j.img2.cols) + "x" + std::to_string(j.img2.rows));
    cv::Mat3b refined = j.img2.clone();
    result.copyTo(refined, j.hole);
    ++summary_.refined;
    if (j.img2_ref.IsMember()) {  // recorded once its tar is rewritten
      shard_.refined[j.img2_ref.member] = EncodePng(refined);
      shard_.ids.push_back(j.id);
      return;
    }
    WriteFileAtomically(j.img2_ref.path, EncodePng(refined));
    Record(j.id);
  }

  const std::string dataset_;
  const RefinePassOptions& o_;
  const std::string manifest_, work_, img_ext_, mask_ext_;
  const bool batched_;  // the command takes a {list} of samples
  std::FILE* record_ = nullptr;
  RefineSummary summary_;
  std::vector<Job> jobs_;
  OpenShard shard_;
};

}  // namespace

RefineSummary RefineDataset(const std::string& dataset, const RefinePassOptions& o) {
  o.Check();
  return RefineRun(dataset, o).Run();
}

}  // namespace fa
