// Issue #13: names that are not UTF-8 are stored escaped, reversibly, never replaced.
#include <gtest/gtest.h>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/layout.h"
#include "flowanything/testing/test_data.h"

namespace fa {
namespace {

TEST(NonUtf8, EscapeIsReversibleAndKeepsUtf8) {
  EXPECT_EQ(EscapeNonUtf8("plain_ascii"), "plain_ascii");
  EXPECT_EQ(EscapeNonUtf8("caf\xc3\xa9 100%"), "caf\xc3\xa9 100%");  // valid UTF-8: unchanged
  EXPECT_EQ(EscapeNonUtf8("caf\xff"), "caf%FF");
  EXPECT_EQ(EscapeNonUtf8("a%\xfe\xc3\xa9"), "a%25%FE\xc3\xa9");  // '%' escaped only when needed
  EXPECT_EQ(EscapeNonUtf8("\xc3"), "%C3");                        // a cut-short sequence
  EXPECT_EQ(EscapeNonUtf8("\xed\xa0\x80"), "%ED%A0%80");          // a surrogate
  EXPECT_EQ(EscapeNonUtf8("\xc0\xaf"), "%C0%AF");                 // overlong
  for (const std::string& s : std::vector<std::string>{"caf\xff", "a%\xfe\xc3\xa9", "%41\x80", std::string("\x00\xff", 2)}) {
    const std::string e = EscapeNonUtf8(s);
    EXPECT_TRUE(IsValidUtf8(e)) << e;
    EXPECT_EQ(UnescapeNonUtf8(e), s) << e;
  }
  EXPECT_EQ(SampleStem("/photos/caf\xff.png"), "caf%FF");
  EXPECT_EQ(SampleStem("/photos/a.x.png"), "a.x");
}

TEST(NonUtf8, JsonLinesKeepNamesDistinct) {
  const nlohmann::json j = {{"id", "caf\xff_000"}, {"other", "caf\xfe_000"}, {"list", {"\x80"}}, {"n", 1}};
  const std::string text = JsonLineText(j);
  EXPECT_EQ(text.find("\xef\xbf\xbd"), std::string::npos) << text;  // no U+FFFD
  const nlohmann::json back = nlohmann::json::parse(text);
  EXPECT_EQ(back["id"], "caf%FF_000");
  EXPECT_EQ(back["other"], "caf%FE_000");
  EXPECT_EQ(back["list"][0], "%80");
  EXPECT_EQ(back["n"], 1);
  EXPECT_EQ(JsonLineText({{"id", "ok"}}), "{\"id\":\"ok\"}\n");
}

}  // namespace
}  // namespace fa
