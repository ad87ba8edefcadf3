#pragma once
// Where encoded samples go, one implementation per layout family: a folder tree (samples, flat)
// or tar shards (webdataset). A sink appends a sample's manifest line only once the sample is
// complete on disk.
#include <algorithm>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "flowanything/controllers/in_order.h"
#include "flowanything/controllers/run_plan.h"
#include "flowanything/dataset/manifest.h"
#include "flowanything/dataset/sample_writer.h"

namespace fa {

class SampleSink {
 public:
  virtual ~SampleSink() = default;
  // Sample number `ordinal` of the run (RunPlan::Ordinal) is encoded: store it.
  virtual void Put(long ordinal, EncodedSample sample) = 0;
  // Sample `ordinal` will not come (its input failed).
  virtual void Fail(long ordinal) = 0;
  // The run ends (finished or stopped): record whatever is complete.
  virtual void Flush() {}
};

// samples/flat: files written atomically by SampleWriter, then the manifest line. Lines are
// appended in the order of `expected` (the run's ordinals), whatever order workers finish in, so
// the manifest does not depend on the thread count (unless more than kMaxHeld wait behind one
// slow sample: then they go in as they are); Flush appends the rest of a stopped run.
class DirectorySink : public SampleSink {
 public:
  DirectorySink(const std::string& out, const WriterOptions& options, Manifest* manifest, std::vector<long> expected)
      : writer_(out, options), manifest_(manifest), lines_(std::move(expected), kMaxHeld) {}
  void Put(long ordinal, EncodedSample sample) override;
  void Fail(long ordinal) override;
  void Flush() override;

 private:
  void Accounted(long ordinal, std::optional<nlohmann::json> line);
  static constexpr size_t kMaxHeld = 64;  // more waiting: appended out of order
  SampleWriter writer_;
  Manifest* manifest_;
  std::mutex mutex_;
  InOrder<nlohmann::json> lines_;  // accounted for, waiting for earlier ones
};

// webdataset: sample ordinal o belongs to tar o / size; a tar is written as NAME.partial while
// samples arrive, renamed when every ordinal in it is accounted for (written or failed), and only
// then are its manifest lines appended. A tar with a write error is never renamed: it stays
// debris that a resume removes and redoes. Members go into a tar in the order of `expected` (the
// run's ordinals) and tars' lines into the manifest in tar order, whatever order workers finish
// in, so tars and manifest do not depend on the thread count (unless more than kMaxHeld samples
// of a tar wait behind one slow sample: then those go in as they are).
class TarShardSink : public SampleSink {
 public:
  TarShardSink(std::string dir, const RunPlan& plan, Manifest* manifest, const std::vector<long>& expected);
  ~TarShardSink() override;
  void Put(long ordinal, EncodedSample sample) override;
  void Fail(long ordinal) override;
  void Flush() override;
  // A kill between renaming a tar and appending its lines leaves lines missing: take them from
  // the tar's own json members.
  void RecoverLines(long tar);

 private:
  struct State;
  void Accounted(long ordinal, std::optional<EncodedSample> sample);
  void Write(long t, State& s, long ordinal, EncodedSample& sample);
  void Finalize(long t, State& s);
  void AppendFinishedLines();
  long TarSize(long t) const { return std::min<long>(plan_.tar_shard_size, plan_.total - t * plan_.tar_shard_size); }
  std::string dir_;
  const RunPlan& plan_;
  Manifest* manifest_;
  std::map<long, std::vector<long>> order_;  // per tar: its ordinals in this run, in order
  std::vector<long> tars_;                   // the tars of this run, in order
  size_t next_tar_ = 0;                      // tars_[next_tar_]: the next whose lines go in
  std::map<long, std::vector<nlohmann::json>> finished_;  // renamed tars' lines, waiting for earlier tars
  std::mutex mutex_;
  std::map<long, std::unique_ptr<State>> open_;
  static constexpr size_t kMaxHeld = 8;  // samples of one tar waiting (about 3 MB each at 640x480)
};

}  // namespace fa
