#pragma once
// The on-disk layouts of a generated dataset, and the one rule from (sample id, role) to a path.
// Every reader and writer asks this file where a sample's file lives.
#include <string>

#include "flowanything/util/enum_names.h"

namespace fa {

enum class Layout {
  kSamples,     // ID/ROLE.EXT                      (one folder per sample)
  kFlat,        // FOLDER/ID.EXT, FOLDER per role   (MPI-Flow's loader: image_1/ image_2/ flow/ ...)
  kWebDataset,  // KEY.ROLE.EXT members of .tar shards, KEY = ID without dots
};
enum class FlowFormat { kFlo, kKitti, kBoth };
inline constexpr EnumName<Layout> kLayoutNames[] = {
    {Layout::kSamples, "samples"}, {Layout::kFlat, "flat"}, {Layout::kWebDataset, "webdataset"}};
inline constexpr EnumName<FlowFormat> kFlowFormatNames[] = {
    {FlowFormat::kFlo, "flo"}, {FlowFormat::kKitti, "kitti"}, {FlowFormat::kBoth, "both"}};

Layout ParseLayout(const std::string& name);       // samples | flat | webdataset; OptionError("layout")
const char* LayoutName(Layout layout);
FlowFormat ParseFlowFormat(const std::string& name);  // flo | kitti | both; OptionError("format")

// "<stem>_<pair:03d>"
std::string SampleId(const std::string& stem, int pair);
// The stem of an input file as sample ids use it: the file name less its extension, with bytes
// that are not UTF-8 escaped (EscapeNonUtf8 in jsonl.h: "%FF"), so that the id written to the
// manifest, the files' names on disk and the id a --resume computes are the same string.
std::string SampleStem(const std::string& path);

class DatasetLayout {
 public:
  explicit DatasetLayout(Layout layout) : layout_(layout) {}
  Layout layout() const { return layout_; }
  // The path of sample `id`'s file of `role` (img1 img2 flow valid occ hole depth1 depth2 preview)
  // with extension `ext` (".png"), relative to the dataset folder (a tar member name for webdataset).
  std::string RelPath(const std::string& id, const std::string& role, const std::string& ext) const;
  // The folder of a role in the flat layout: img1 -> image_1, depth2 -> depth_2, others as named.
  static std::string FlatFolder(const std::string& role);
  // The webdataset key of an id: dots become '_' (the webdataset library splits keys at the first dot).
  static std::string WebDatasetKey(const std::string& id);
  // The sample id that a file or folder name of the samples/flat layouts belongs to: the name less
  // ".partial" (io/file.h's temporary names) and a file extension ("a_000.partial" -> "a_000",
  // "a_000.png" -> "a_000").
  static std::string SampleIdOfName(std::string name);

 private:
  Layout layout_;
};

// Names of a run's record files; `shard_suffix` is "" or "-shard-IIIII-of-NNNNN".
inline std::string ManifestFileName(const std::string& shard_suffix) { return "manifest" + shard_suffix + ".jsonl"; }
inline std::string FailuresFileName(const std::string& shard_suffix) { return "failures" + shard_suffix + ".jsonl"; }

}  // namespace fa
