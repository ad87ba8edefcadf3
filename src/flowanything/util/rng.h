#pragma once
// A small deterministic random generator. std:: distributions are implementation-defined, so the
// uniform draw is computed here from raw bits: the same seed gives the same motions everywhere.
#include <cstdint>
#include <string_view>

namespace fa {

// SplitMix64 (Steele, Lea, Flood 2014): tiny state, good enough for sampling motions.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  uint64_t NextU64() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1) with 53 random bits.
  double Uniform01() { return static_cast<double>(NextU64() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform01(); }
  // +1 or -1 with equal probability.
  double Sign() { return (NextU64() >> 63) ? 1.0 : -1.0; }

 private:
  uint64_t state_;
};

// FNV-1a, for deriving per-sample seeds from names: stable across runs and machines.
inline uint64_t HashString(std::string_view s, uint64_t h = 0xcbf29ce484222325ull) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

// The seed of pair `pair_index` of the image named `stem` in a run seeded with `run_seed`.
inline uint64_t SampleSeed(uint64_t run_seed, std::string_view stem, int pair_index) {
  Rng mix(HashString(stem, run_seed ^ 0x5bd1e995ull) + static_cast<uint64_t>(pair_index) * 0x9E3779B97F4A7C15ull);
  return mix.NextU64();
}

}  // namespace fa
