#pragma once
// failures.jsonl: one line per input that failed ({path, depth, stage, message}); made on the
// first failure. Failures kept from an earlier run (see RunPlan::kept_failures) are written first
// and count.
#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "flowanything/controllers/input_list.h"
#include "flowanything/dataset/jsonl.h"

namespace fa {

class FailureLog {
 public:
  FailureLog(const std::string& path, const std::vector<nlohmann::json>& kept);
  // Records one failure; returns the count so far (kept ones included).
  long Record(const InputItem& item, const std::string& stage, const std::string& message);
  long count() const { return count_; }

 private:
  JsonLinesFile file_;
  std::atomic<long> count_;
};

}  // namespace fa
