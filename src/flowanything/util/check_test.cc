// util/check.h: a failed FA_CHECK is an fa::InternalError saying where, never an fa::Error.
#include <gtest/gtest.h>

#include <string>

#include "flowanything/util/check.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

int Checked(int n) {
  FA_CHECK(n > 0) << "n = " << n;
  return n;
}

TEST(Check, PassesThrough) { EXPECT_EQ(Checked(3), 3); }

TEST(Check, FailureSaysWhereAndIsNotAUserError) {
  try {
    Checked(-2);
    FAIL() << "no throw";
  } catch (const Error&) {
    FAIL() << "an internal check must not look like a user error";
  } catch (const InternalError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind("internal check failed at flowanything/util/check_test.cc:", 0), 0u) << m;
    EXPECT_NE(m.find(": n > 0: n = -2"), std::string::npos) << m;
  }
}

TEST(Check, ConditionOnlyWithoutDetail) {
  try {
    FA_CHECK(1 + 1 == 3);
    FAIL() << "no throw";
  } catch (const InternalError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.substr(m.size() - 12), ": 1 + 1 == 3") << m;
  }
}

}  // namespace
}  // namespace fa
