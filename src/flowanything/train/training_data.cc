#include "flowanything/train/training_data.h"

#include <algorithm>
#include <map>
#include <mutex>
#include <numeric>

#include "flowanything/train/data_spec.h"
#include "flowanything/util/error.h"
#include "flowanything/util/rng.h"

namespace fa::train {
namespace {

constexpr int kMaxCandidates = 100;

// A seed from (seed, stream, value): one SplitMix64 step over a mix of the three.
uint64_t MixSeed(uint64_t seed, uint64_t stream, uint64_t value) {
  Rng r(seed ^ (stream * 0x9E3779B97F4A7C15ull));
  const uint64_t a = r.NextU64();
  Rng r2(a + value * 0xD1B54A32D192ED03ull);
  return r2.NextU64();
}
constexpr uint64_t kPermutationStream = 0x7065726d;  // "perm"
constexpr uint64_t kAugmentStream = 0x61756721;      // "aug!"

}  // namespace

void TrainingDataOptions::Check() const {
  ParseDataSpec(spec);
  AugmentOptions a;
  a.crop_h = crop_h;
  a.crop_w = crop_w;
  a.Check();
}

struct TrainingData::Impl {
  TrainingDataOptions options;
  std::vector<DataSpecItem> items;
  std::vector<std::vector<SampleRef>> samples;  // per item
  std::vector<AugmentOptions> augment;          // per item
  std::vector<int64_t> ends;                    // cumulative weighted sizes
  int64_t size = 0;
  std::vector<std::string> notes;               // warnings from the listers, for the user

  std::mutex mutex;  // guards the permutation cache
  std::map<int64_t, std::shared_ptr<const std::vector<int64_t>>> permutations;

  const SampleRef& AtMix(int64_t m) const {
    const size_t item = static_cast<size_t>(std::upper_bound(ends.begin(), ends.end(), m) - ends.begin());
    const int64_t start = item == 0 ? 0 : ends[item - 1];
    const std::vector<SampleRef>& v = samples[item];
    return v[static_cast<size_t>((m - start) % static_cast<int64_t>(v.size()))];
  }
  size_t ItemOfMix(int64_t m) const {
    return static_cast<size_t>(std::upper_bound(ends.begin(), ends.end(), m) - ends.begin());
  }

  // The permutation of the weighted mix for `epoch` (Fisher-Yates from Rng(seed, epoch)); a few are
  // cached, since consecutive steps use the same one.
  std::shared_ptr<const std::vector<int64_t>> Permutation(int64_t epoch) {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = permutations.find(epoch);
    if (it != permutations.end()) return it->second;
    auto p = std::make_shared<std::vector<int64_t>>(static_cast<size_t>(size));
    std::iota(p->begin(), p->end(), int64_t{0});
    Rng rng(MixSeed(options.seed, kPermutationStream, static_cast<uint64_t>(epoch)));
    for (int64_t i = size - 1; i > 0; --i) {
      const int64_t j = std::min<int64_t>(i, static_cast<int64_t>(rng.Uniform01() * static_cast<double>(i + 1)));
      std::swap((*p)[static_cast<size_t>(i)], (*p)[static_cast<size_t>(j)]);
    }
    if (permutations.size() >= 3) permutations.erase(permutations.begin());
    permutations[epoch] = p;
    return p;
  }

  int64_t MixIndex(int64_t k, int candidate) {
    const int64_t epoch = k / size, pos = k % size;
    return (*Permutation(epoch))[static_cast<size_t>((pos + candidate) % size)];
  }
};

TrainingData::TrainingData(const TrainingDataOptions& options) : impl_(std::make_shared<Impl>()) {
  options.Check();
  Impl& d = *impl_;
  d.options = options;
  d.items = ParseDataSpec(options.spec);
  std::vector<std::string> kinds;
  for (const DataSpecItem& item : d.items) kinds.push_back(item.kind);
  const bool only_kitti = std::all_of(kinds.begin(), kinds.end(), [](const std::string& k) { return k == "kitti"; });
  const bool mixed = std::any_of(kinds.begin(), kinds.end(), [&](const std::string& k) { return k != kinds[0]; });
  for (const DataSpecItem& item : d.items) {
    d.samples.push_back(ListSamples(item.kind, item.path, &d.notes));
    AugmentOptions a = DefaultAugmentFor(item.kind, options.crop_h, options.crop_w);
    // The official stage mixes: KITTI alone is RAFT's / SEA-RAFT's kitti fine-tuning stage (scale
    // -0.2..0.4, no flip); Things within a mix is the 'sintel' stage's C+T+K+S+H (-0.2..0.6).
    if (item.kind == "kitti" && only_kitti) a.min_scale = -0.2, a.max_scale = 0.4, a.do_flip = false;
    if (item.kind.starts_with("things") && mixed) a.min_scale = -0.2, a.max_scale = 0.6;
    a.enabled = options.augment;
    a.Check();
    d.augment.push_back(a);
    d.size += static_cast<int64_t>(d.samples.back().size()) * item.weight;
    d.ends.push_back(d.size);
  }
}

int64_t TrainingData::size() const { return impl_->size; }
int TrainingData::items() const { return static_cast<int>(impl_->items.size()); }
const std::vector<std::string>& TrainingData::Notes() const { return impl_->notes; }
const AugmentOptions& TrainingData::AugmentFor(int item) const { return impl_->augment.at(static_cast<size_t>(item)); }

const SampleRef& TrainingData::RefFor(int64_t k) const {
  if (k < 0) throw Error("TrainingData: negative sample number");
  return impl_->AtMix(impl_->MixIndex(k, 0));
}

TrainSample TrainingData::Load(int64_t k, std::vector<std::string>* skipped) const {
  if (k < 0) throw Error("TrainingData: negative sample number");
  Impl& d = *impl_;
  std::string last;
  for (int c = 0; c < kMaxCandidates; ++c) {
    const int64_t m = d.MixIndex(k, c);
    const SampleRef& ref = d.AtMix(m);
    try {
      const RawSample raw = LoadRawSample(ref);
      Rng rng(MixSeed(d.options.seed, kAugmentStream, static_cast<uint64_t>(k)));
      return Augment(raw, d.augment[d.ItemOfMix(m)], rng);
    } catch (const std::bad_alloc&) {
      throw;
    } catch (const std::exception& e) {
      last = ref.name + ": " + FirstLine(e.what());
      if (skipped) skipped->push_back(last);
    }
  }
  throw Error("training data: " + std::to_string(kMaxCandidates) + " samples in a row could not be read (the last: " + last + ")");
}

std::string TrainingData::Describe() const {
  std::string out;
  for (size_t i = 0; i < impl_->items.size(); ++i) {
    const DataSpecItem& item = impl_->items[i];
    if (i) out += " + ";
    out += item.kind + ":" + item.path;
    if (item.weight != 1) out += " x" + std::to_string(item.weight);
    out += " (" + std::to_string(impl_->samples[i].size()) + (i == 0 ? " samples)" : ")");
  }
  return out;
}

}  // namespace fa::train
