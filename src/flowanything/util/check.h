#pragma once
// FA_CHECK(cond) << "detail": an internal invariant, i.e. a bug of ours when it fails, never
// something a user can cause (those are fa::Error, util/error.h, with a message about their input).
//
// A failed check throws fa::InternalError, which is deliberately not an fa::Error: nothing that
// catches user errors (a run recording a bad photo and going on, the CLI's "error:" line and
// exit code 1) takes it for one. It reaches the CLI's "internal error:" line (exit code 3) like
// any other bug, and a test can EXPECT_THROW it. We throw rather than abort so that a library
// caller keeps control, and the message says where: "internal check failed at
// flowanything/eval/metrics.cc:18: pred.size() == gt.size(): detail".
//
// The condition is always evaluated (release builds too); keep it cheap.
#include <sstream>
#include <stdexcept>
#include <string>

namespace fa {

class InternalError : public std::logic_error {
 public:
  explicit InternalError(const std::string& message) : std::logic_error(message) {}
};

namespace check_detail {

// Collects the message of a failed check; only ever built when the check has failed.
class Failure {
 public:
  Failure(const char* file, int line, const char* condition) {
    std::string f = file;  // from "flowanything/": the build machine's folders say nothing
    const size_t at = f.rfind("flowanything/");
    stream_ << "internal check failed at " << (at == std::string::npos ? f : f.substr(at)) << ":" << line << ": "
            << condition;
  }
  template <typename T>
  Failure& operator<<(const T& detail) {
    stream_ << (first_detail_ ? ": " : "") << detail;
    first_detail_ = false;
    return *this;
  }
  std::string message() const { return stream_.str(); }

 private:
  std::ostringstream stream_;
  bool first_detail_ = true;
};

// `Thrower() & failure` has lower precedence than <<, so the macro's details attach first.
struct Thrower {
  [[noreturn]] void operator&(const Failure& f) const { throw InternalError(f.message()); }
};

}  // namespace check_detail
}  // namespace fa

#define FA_CHECK(condition)          \
  (condition) ? static_cast<void>(0) \
              : ::fa::check_detail::Thrower() & ::fa::check_detail::Failure(__FILE__, __LINE__, #condition)
