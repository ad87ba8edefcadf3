#pragma once
// What a dataset run will do, decided before any work starts: this shard's inputs, the debris of
// an interrupted run to remove, the samples already done, the failures kept from before, and the
// to-do list. MakeRunPlan is pure (no I/O): it works on a DiskState that ScanRunFolder reads.
#include <map>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flowanything/controllers/input_list.h"
#include "flowanything/dataset/layout.h"
#include "flowanything/dataset/shard.h"

namespace fa {

// A run folder as it is on disk (what the plan needs of it).
struct DiskEntry {
  std::string path;  // relative to the run folder
  bool directory = false;
};
struct DiskState {
  std::set<std::string> done_ids;                 // ids in this shard's manifest
  std::map<std::string, std::string> tar_of_id;   // webdataset: the "shard" each manifest line names
  std::vector<DiskEntry> entries;                 // everything under the folder, parents before children
  std::vector<nlohmann::json> failures;           // this shard's failures log, lines in order
};

struct PlanOptions {
  Layout layout = Layout::kSamples;
  int pairs_per_image = 1;  // >= 1
  bool resume = false;
  Shard shard;
  int tar_shard_size = 1000;  // >= 1, samples per tar
};

struct RunPlan {
  struct Todo {
    size_t index = 0;        // into items
    std::vector<int> pairs;  // pair indices still to make
  };
  std::vector<InputItem> items;      // this shard's inputs, in input order
  std::vector<Todo> todo;            // what is left, in input order
  long total = 0;                    // samples of this shard (items x pairs)
  long skipped = 0;                  // already done
  std::vector<std::string> debris;   // relative paths to remove before starting
  std::vector<long> tars_to_recover; // complete tars whose manifest lines a kill cut off
  std::vector<nlohmann::json> kept_failures;  // failures of inputs not retried (they still count)

  long Ordinal(size_t index, int pair) const { return static_cast<long>(index) * pairs_per_image + pair; }
  int pairs_per_image = 1;
  int tar_shard_size = 1000;
  std::string tar_prefix;
  std::string TarName(long tar) const;  // PREFIX000012.tar
  long Tars() const { return (total + tar_shard_size - 1) / tar_shard_size; }
};

// Throws fa::Error when a webdataset resume finds tars made from a different input list.
RunPlan MakeRunPlan(const std::vector<InputItem>& inputs, const PlanOptions& options, const DiskState& disk);

// True for names of this shard's tars: PREFIX + 6 digits + ".tar" or ".tar.partial".
bool IsRunTar(const std::string& prefix, const std::string& name);

// Reads what MakeRunPlan needs from `out` (the manifest leniently: a line cut short is ignored).
DiskState ScanRunFolder(const std::string& out, const Shard& shard);

}  // namespace fa
