#pragma once
// The benchmarks of `flowanything eval --model` and the trainer's validation (`--val KIND:PATH`):
// their names and the dataset kind (list_samples.h) each one is listed as.
#include <string>
#include <vector>

#include "flowanything/datasets/sample_ref.h"

namespace fa {

enum class BenchmarkKind { kSintel, kKitti, kMiddlebury, kGenerated };
// sintel | kitti | middlebury | generated; anything else is OptionError("benchmark").
BenchmarkKind ParseBenchmarkKind(const std::string& name);

// The pairs of the benchmark folder `root` (ListSamples of its dataset kind): Sintel's `pass`
// (clean | final, else OptionError("pass")); KITTI with its flow_noc; Middlebury; a generated
// dataset of any layout, webdataset members read in place. SampleRef::id names each pair.
std::vector<SampleRef> ListBenchmark(BenchmarkKind kind, const std::string& root, const std::string& pass = "clean");

}  // namespace fa
