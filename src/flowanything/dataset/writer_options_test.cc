// WriterOptions::Check: the writer's enums are known values, else an OptionError naming the field.
#include <gtest/gtest.h>

#include "flowanything/dataset/layout.h"
#include "flowanything/dataset/sample_writer.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

TEST(WriterOptionsCheck, KnownFormatAndLayout) {
  for (const auto& f : kFlowFormatNames)
    for (const auto& l : kLayoutNames) EXPECT_NO_THROW((WriterOptions{f.value, l.value, true, true}.Check()));
  try {
    WriterOptions{static_cast<FlowFormat>(7), Layout::kFlat}.Check();
    FAIL();
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "format");
    EXPECT_STREQ(e.what(), "format: not a known format (flo, kitti, both)");
  }
  try {
    WriterOptions{FlowFormat::kFlo, static_cast<Layout>(-1)}.Check();
    FAIL();
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "layout");
  }
  for (const auto& l : kLayoutNames) EXPECT_EQ(ParseLayout(l.name), l.value);
  for (const auto& f : kFlowFormatNames) EXPECT_EQ(ParseFlowFormat(f.name), f.value);
}

}  // namespace
}  // namespace fa
