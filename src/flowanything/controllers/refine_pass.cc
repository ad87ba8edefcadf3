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

RefineSummary RefineDataset(const std::string& dataset, const RefinePassOptions& o) {
  o.Check();
  const std::string manifest = dataset + "/" + ManifestFileName("");
  if (!fs::exists(manifest)) throw FileError(manifest, "missing: not a generated dataset (sharded runs: flowanything merge first)");
  const DirLock lock(dataset);  // one pass (or generate run) at a time in a folder
  // Leniently, as a resumed generate run reads it: a last line cut short by a kill is not a sample.
  const std::vector<ManifestRecord> records = ReadManifestRecords(manifest, JsonLinesMode::kLenient);
  // Complete lines of the record only: a line cut short by a kill does not count.
  std::set<std::string> done;
  const std::string record_path = RefineRecordPath(dataset);
  if (fs::exists(record_path)) {
    const std::vector<unsigned char> bytes = ReadFileBytes(record_path);
    std::string line;
    for (unsigned char c : bytes) {
      if (c == '\n') {
        if (!line.empty()) done.insert(line);
        line.clear();
      } else {
        line.push_back(static_cast<char>(c));
      }
    }
    if (!line.empty()) {  // drop the cut-short tail so that appends start on a fresh line
      std::string kept;
      for (const std::string& d : done) kept += d + "\n";
      WriteFileBytes(record_path, kept.data(), kept.size());
    }
  }
  // Leftovers of a killed run (exchange files, half-written images) go.
  const std::string work = dataset + "/.inpaint-work";
  std::error_code ec;
  fs::remove_all(work, ec);
  fs::create_directories(work);
  std::FILE* record = std::fopen(record_path.c_str(), "ab");
  if (!record) throw FileError(record_path, "cannot write");
  RefineSummary summary;
  std::vector<Job> jobs;
  OpenShard shard;
  const std::string img_ext = "." + o.exchange_ext, mask_ext = o.exchange_ext == "ppm" ? ".pgm" : ".png";

  auto finish = [&](Job& j, const cv::Mat3b& result) {
    if (result.size() != j.img2.size())
      throw Error("inpaint: result for sample " + j.id + " is " + std::to_string(result.cols) + "x" +
                  std::to_string(result.rows) + ", img2 is " + std::to_string(j.img2.cols) + "x" + std::to_string(j.img2.rows));
    cv::Mat3b refined = j.img2.clone();
    result.copyTo(refined, j.hole);  // only fill pixels change
    ++summary.refined;
    if (j.img2_ref.IsMember()) {  // recorded once its tar is rewritten
      shard.refined[j.img2_ref.member] = EncodePng(refined);
      shard.ids.push_back(j.id);
      return;
    }
    WriteFileAtomically(j.img2_ref.path, EncodePng(refined));
    std::fprintf(record, "%s\n", j.id.c_str());
    std::fflush(record);
  };
  // The open tar's refined members go in (one atomic rewrite), then their ids into the record: a
  // kill before the rename leaves the tar as it was, and those samples are redone.
  auto close_shard = [&]() {
    if (!shard.refined.empty()) ReplaceTarMembers(shard.path, shard.refined);
    for (const std::string& id : shard.ids) std::fprintf(record, "%s\n", id.c_str());
    std::fflush(record);
    shard = OpenShard{};
  };
  auto run_batch = [&]() {
    if (jobs.empty()) return;
    if (o.command.find("{list}") != std::string::npos) {
      const std::string list = work + "/batch.txt";
      std::string text;
      for (const Job& j : jobs) text += j.image + "\t" + j.mask + "\t" + j.out + "\n";
      WriteFileBytes(list, text.data(), text.size());
      RunShell(Replace(o.command, "{list}", ShellQuote(list)), "the batch from sample " + jobs.front().id);
    }
    for (Job& j : jobs) {
      if (o.command.find("{list}") == std::string::npos)
        RunShell(Replace(Replace(Replace(o.command, "{image}", ShellQuote(j.image)), "{mask}", ShellQuote(j.mask)), "{out}",
                         ShellQuote(j.out)),
                 "sample " + j.id);
      if (!fs::exists(j.out)) throw Error("the inpaint command wrote no " + j.out + " for sample " + j.id);
      const cv::Mat out = ReadPhoto(j.out);
      finish(j, out);
      fs::remove(j.image, ec);
      fs::remove(j.mask, ec);
      fs::remove(j.out, ec);
    }
    jobs.clear();
  };

  try {
    for (const ManifestRecord& r : records) {
      if (o.limit >= 0 && summary.refined + static_cast<long>(jobs.size()) >= o.limit) break;
      const std::string& id = r.id;
      const std::string where = manifest + " (" + id + ")";
      if (r.shard != shard.name) {  // webdataset: the samples of the tar before are finished first
        run_batch();
        close_shard();
        if (!r.shard.empty()) {
          shard.name = r.shard;
          shard.path = ResolveInside(dataset, r.shard, where);
          shard.index = IndexTar(shard.path);
        }
      }
      if (done.count(id)) {
        ++summary.skipped;
        continue;
      }
      const auto img2 = r.files.find("img2"), hole = r.files.find("hole");
      if (img2 == r.files.end() || hole == r.files.end()) throw FileError(manifest, "sample " + id + " lists no img2 or hole file");
      // A file of the dataset, or a member of the sample's tar, read in place.
      auto ref = [&](const std::string& rel) {
        if (shard.name.empty()) return FileRef::File(ResolveInside(dataset, rel, where));
        const auto m = shard.index.find(rel);
        if (m == shard.index.end()) throw FileError(shard.path, "has no member " + rel + " (sample " + id + ")");
        return FileRef{shard.path, m->second.offset, m->second.size, rel};
      };
      Job j;
      j.id = id;
      j.img2_ref = ref(img2->second);
      j.hole_ref = ref(hole->second);
      j.img2 = ReadPhotoRef(j.img2_ref);
      const cv::Mat1b h = ReadMaskRef(j.hole_ref);
      if (h.size() != j.img2.size()) throw FileError(j.hole_ref.Describe(), "fill mask and img2 sizes differ");
      j.hole = h != 0;
      if (cv::countNonZero(j.hole) == 0) {
        ++summary.empty;
        std::fprintf(record, "%s\n", id.c_str());
        std::fflush(record);
        continue;
      }
      cv::Mat3b input = j.img2.clone();
      input.setTo(cv::Scalar(0, 0, 0), j.hole);  // the inpainter never sees earlier fills
      if (o.model) {
        finish(j, o.model->Fill(input, j.hole / 255, cv::Mat1f(input.size(), 0.f)));
        continue;
      }
      std::string stem = id;
      for (char& c : stem)
        if (c == '/') c = '_';
      j.image = work + "/" + stem + ".image" + img_ext;
      j.mask = work + "/" + stem + ".mask" + mask_ext;
      j.out = work + "/" + stem + ".out" + img_ext;
      auto encode = [](const cv::Mat& m, const std::string& ext) {
        return ext == ".png" ? EncodePng(m) : EncodeWithPlugin(m, ext);
      };
      WriteFileBytes(j.image, encode(input, img_ext));
      WriteFileBytes(j.mask, encode(j.hole, mask_ext));
      jobs.push_back(std::move(j));
      if (o.command.find("{list}") == std::string::npos || static_cast<int>(jobs.size()) >= o.batch) run_batch();
    }
    run_batch();
    close_shard();
  } catch (...) {
    std::fclose(record);
    throw;
  }
  std::fclose(record);
  fs::remove_all(work, ec);
  return summary;
}

}  // namespace fa
