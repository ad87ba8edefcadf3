#include "flowanything/controllers/failure_log.h"

namespace fa {

FailureLog::FailureLog(const std::string& path, const std::vector<nlohmann::json>& kept)
    : file_(path, kept, /*lazy=*/true), count_(static_cast<long>(kept.size())) {}

long FailureLog::Record(const InputItem& item, const std::string& stage, const std::string& message) {
  file_.Append({{"path", item.image}, {"depth", item.depth}, {"stage", stage}, {"message", message}});
  return ++count_;
}

}  // namespace fa
