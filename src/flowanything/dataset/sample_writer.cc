#include "flowanything/dataset/sample_writer.h"

#include "flowanything/dataset/layout.h"
#include "flowanything/dataset/manifest.h"
#include "flowanything/dataset/manifest_record.h"

#include <algorithm>
#include <cstdio>
#include <functional>
#include <filesystem>
#include <fstream>

#include "flowanything/viz/colour_wheel.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/util/parallel.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {

namespace {

struct PendingFile {
  std::string role, rel_path;
  std::function<std::vector<unsigned char>()> encode;
};

ManifestRecord MakeRecord(const Pair& pair, const SampleInfo& info, const std::vector<EncodedFile>& files) {
  ManifestRecord r;
  r.id = info.id;
  r.source = info.source;
  r.depth = info.depth_source;
  r.depth_kind = info.depth_kind;
  r.seed = info.seed;
  r.pair = info.pair_index;
  r.width = pair.img1.cols;
  r.height = pair.img1.rows;
  r.intrinsics = info.intrinsics;
  r.motion = pair.motion;
  r.planes = info.planes;
  r.disparity_min = info.p_min;
  r.disparity_max = info.p_max;
  for (const EncodedFile& f : files) r.files[f.role] = f.rel_path;
  r.objects = static_cast<int>(pair.segments.empty() ? 0 : pair.segments.size() - 1);
  for (const SegmentRecord& sr : pair.segments) {
    SegmentEntry e{sr.label, sr.instance, sr.area, sr.motion, std::nullopt};
    if (sr.label > 0) e.own = sr.own;
    r.segments.push_back(e);
  }
  r.stats = pair.stats;
  r.objects_requested = pair.objects_requested;
  r.filler = pair.filler;
  r.fill = pair.fill;
  r.out_of_frame_fraction = pair.outside.empty() ? 0.0 : cv::countNonZero(pair.outside) / double(pair.outside.total());
  return r;
}

}  // namespace

void WriterOptions::Check() const {
  if (!IsKnownEnum(kFlowFormatNames, format))
    throw OptionError("format", ": not a known format (" + EnumNameList(kFlowFormatNames) + ")");
  if (!IsKnownEnum(kLayoutNames, layout))
    throw OptionError("layout", ": not a known layout (" + EnumNameList(kLayoutNames) + ")");
}

SampleWriter::SampleWriter(std::string out_dir, WriterOptions options) : out_dir_(std::move(out_dir)), options_(options) {
  options_.Check();
  std::error_code ec;
  fs::create_directories(out_dir_, ec);
  if (ec || !fs::is_directory(out_dir_)) throw FileError(out_dir_, "cannot create output folder (" + ec.message() + ")");
  // Probe writability now rather than after the first expensive sample.
  const std::string probe = out_dir_ + "/.write-probe";
  {
    std::ofstream f(probe);
    if (!f) throw FileError(out_dir_, "output folder is not writable");
  }
  fs::remove(probe, ec);
}

EncodedSample SampleWriter::Encode(const Pair& pair, const SampleInfo& info,
                                   const std::shared_ptr<const std::vector<unsigned char>>& img1_png) {
  const DatasetLayout layout(options_.layout);
  auto rel = [&](const std::string& role, const std::string& ext) { return layout.RelPath(info.id, role, ext); };
  std::vector<PendingFile> pending;
  auto add = [&](std::string role, std::string path, std::function<std::vector<unsigned char>()> encode) {
    pending.push_back({std::move(role), std::move(path), std::move(encode)});
  };
  // img1 is the same for every pair of an image: encode it once.
  const bool img1_cached = cached_img1_.data == pair.img1.data && cached_img1_.size() == pair.img1.size();
  add("img1", rel("img1", ".png"), [&] {
    if (img1_png && !img1_png->empty()) return *img1_png;
    return img1_cached ? cached_img1_png_ : EncodePng(pair.img1);
  });
  add("img2", rel("img2", ".png"), [&] { return EncodePng(pair.img2); });
  if (options_.format != FlowFormat::kKitti)
    add("flow", rel("flow", ".flo"), [&] { return EncodeFlo(pair.flow, pair.valid); });
  if (options_.format != FlowFormat::kFlo)
    add(options_.format == FlowFormat::kBoth ? "flow_kitti" : "flow", rel("flow", ".png"),
        [&] { return EncodeKittiFlow(pair.flow, pair.valid); });
  add("valid", rel("valid", ".png"), [&] { return EncodeMaskPng(pair.valid * 255); });
  add("occ", rel("occ", ".png"), [&] { return EncodeMaskPng(pair.occ * 255); });
  add("hole", rel("hole", ".png"), [&] { return EncodeMaskPng(pair.hole * 255); });
  if (options_.save_depth) {
    add("depth1", rel("depth1", ".pfm"), [&] { return EncodePfm(pair.depth1); });
    add("depth2", rel("depth2", ".pfm"), [&] { return EncodePfm(pair.depth2); });
  }
  if (options_.preview)
    add("preview", rel("preview", ".png"),
        [&] { return EncodePng(SampleSheet(pair.img1, pair.img2, pair.flow, pair.valid, pair.occ, pair.hole)); });
  // Encoding is independent per file and is most of the writer's time.
  EncodedSample out;
  out.id = info.id;
  out.files.resize(pending.size());
  ParallelFor(static_cast<int>(pending.size()), 1, [&](int b, int e) {
    for (int i = b; i < e; ++i) out.files[i] = {pending[i].role, pending[i].rel_path, pending[i].encode()};
  });
  if (!img1_cached) {
    cached_img1_ = pair.img1;
    cached_img1_png_ = out.files[0].bytes;
  }
  out.line = MakeRecord(pair, info, out.files).ToJson();
  return out;
}

void SampleWriter::WriteFiles(const EncodedSample& sample) const {
  if (options_.layout == Layout::kWebDataset) throw Error("webdataset samples are written by TarShards");
  const bool flat = options_.layout == Layout::kFlat;
  const std::vector<EncodedFile>& files = sample.files;

  // Written under io/file.h's temporary names, then renamed into place: a crash leaves only
  // ".partial" debris (samples layout: the folder ID.partial/, renamed whole).
  std::vector<std::string> written;  // flat: final paths of this sample's files, removed again on an error
  std::error_code ec;
  try {
    if (flat) {
      std::vector<AtomicFile> temps;
      temps.reserve(files.size());
      for (const EncodedFile& f : files) {
        const std::string final_path = out_dir_ + "/" + f.rel_path;
        fs::create_directories(fs::path(final_path).parent_path());
        temps.emplace_back(final_path).Write(f.bytes);
        written.push_back(final_path);
      }
      for (AtomicFile& t : temps) t.Commit();  // only when every file is written
    } else {
      AtomicFile dir(out_dir_ + "/" + sample.id);
      fs::remove_all(dir.temp_path(), ec);
      fs::create_directories(dir.temp_path());
      for (const EncodedFile& f : files)
        WriteFileBytes(dir.temp_path() + "/" + fs::path(f.rel_path).filename().string(), f.bytes);
      fs::remove_all(dir.path(), ec);
      dir.Commit();
    }
  } catch (const std::exception& e) {  // the guards have removed the temporaries
    for (const std::string& dst : written) fs::remove(dst, ec);
    throw Error(std::string("writing sample ") + sample.id + " failed: " + e.what());
  }
}

nlohmann::json SampleWriter::Write(const Pair& pair, const SampleInfo& info, Manifest* manifest) {
  const EncodedSample sample = Encode(pair, info);
  WriteFiles(sample);
  if (manifest) manifest->Append(sample.line);
  return sample.line;
}


}  // namespace fa
