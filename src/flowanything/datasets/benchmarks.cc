#include "flowanything/datasets/benchmarks.h"

#include "flowanything/datasets/list_samples.h"
#include "flowanything/util/enum_names.h"
#include "flowanything/util/error.h"

namespace fa {

BenchmarkKind ParseBenchmarkKind(const std::string& name) {
  static constexpr EnumName<BenchmarkKind> kNames[] = {{BenchmarkKind::kSintel, "sintel"},
                                                       {BenchmarkKind::kKitti, "kitti"},
                                                       {BenchmarkKind::kMiddlebury, "middlebury"},
                                                       {BenchmarkKind::kGenerated, "generated"}};
  return EnumFromName(kNames, name, "benchmark", "benchmark");
}

std::vector<SampleRef> ListBenchmark(BenchmarkKind kind, const std::string& root, const std::string& pass) {
  switch (kind) {
    case BenchmarkKind::kSintel:
      if (pass != "clean" && pass != "final") throw OptionError("pass", ": '" + pass + "' (clean, final)");
      return ListSamples("sintel-" + pass, root);
    case BenchmarkKind::kKitti: return ListSamples("kitti", root);
    case BenchmarkKind::kMiddlebury: return ListSamples("middlebury", root);
    case BenchmarkKind::kGenerated: return ListSamples("generated", root);
  }
  return {};
}

}  // namespace fa
