// FileRef: a tar member read in place decodes exactly as the same bytes in a file (photos, flows of
// each member format, masks), errors name TAR:MEMBER; ReplaceTarMembers swaps members' data and
// keeps every other member and the order.
#include "flowanything/io/file_ref.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "flowanything/io/file.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/image_io.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

bool Same(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a.reshape(1) != b.reshape(1)) == 0;
}

FileRef MemberRef(const std::string& tar, const std::string& name) {
  const auto index = IndexTar(tar);
  const TarMember& m = index.at(name);
  return FileRef::Member(tar, m);
}

TEST(FileRef, TarMembersReadAsTheSameFiles) {
  const std::string d = testing::MakeTempDir("file-ref");
  cv::Mat3b img(5, 7);
  cv::randu(img, 0, 255);
  cv::Mat2f flow(5, 7);
  cv::randu(flow, -20.f, 20.f);
  cv::Mat1b valid(5, 7, uchar(1));
  valid(2, 3) = 0;
  const std::vector<std::pair<std::string, std::vector<unsigned char>>> files = {
      {"a.img.png", EncodePng(img)},           {"a.flow.flo", EncodeFlo(flow, valid)},
      {"a.flow.png", EncodeKittiFlow(flow, valid)}, {"a.mask.png", EncodeMaskPng(valid * 255)}};
  {
    TarWriter tar(d + "/s.tar");
    for (const auto& [name, bytes] : files) {
      tar.Add(name, bytes);
      WriteFileBytes(d + "/" + name, bytes);
    }
    tar.Finish();
  }
  for (const auto& [name, bytes] : files) {
    const FileRef file = FileRef::File(d + "/" + name), member = MemberRef(d + "/s.tar", name);
    EXPECT_FALSE(file.IsMember());
    EXPECT_TRUE(member.IsMember());
    EXPECT_EQ(member.Describe(), d + "/s.tar:" + name);
    EXPECT_EQ(ReadFileRefBytes(member, 1 << 20), bytes);
    if (name.find(".flow.") != std::string::npos) {
      const FlowField a = ReadFlowRef(file), b = ReadFlowRef(member);
      EXPECT_TRUE(Same(a.flow, b.flow)) << name;
      EXPECT_TRUE(Same(a.valid, b.valid)) << name;
      EXPECT_EQ(b.valid(2, 3), 0) << name;
    } else {
      EXPECT_TRUE(Same(ReadPhotoRef(file), ReadPhotoRef(member))) << name;
      EXPECT_TRUE(Same(ReadMaskRef(file), ReadMaskRef(member))) << name;
      EXPECT_TRUE(Same(DecodeImageRef(file), DecodeImageRef(member))) << name;
    }
  }
  EXPECT_TRUE(Same(ReadPhotoRef(MemberRef(d + "/s.tar", "a.img.png")), img));
  // A truncated member is an error naming it.
  FileRef cut = MemberRef(d + "/s.tar", "a.img.png");
  cut.size -= 10;
  try {
    ReadPhotoRef(cut);
    FAIL() << "a truncated member was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("s.tar:a.img.png"), std::string::npos) << e.what();
  }
}

TEST(FileRef, ReplaceTarMembersKeepsTheRest) {
  const std::string d = testing::MakeTempDir("tar-replace"), tar = d + "/s.tar";
  {
    TarWriter w(tar);
    w.Add("b.txt", {'b'});
    w.Add("a.txt", {'a', 'a'});
    w.Add("c.txt", {'c'});
    w.Finish();
  }
  ReplaceTarMembers(tar, {{"a.txt", std::vector<unsigned char>(700, 'x')}});
  const auto members = ReadTar(tar);
  ASSERT_EQ(members.size(), 3u);
  EXPECT_EQ(members[0].first, "b.txt");
  EXPECT_EQ(members[1].first, "a.txt");
  EXPECT_EQ(members[1].second, std::vector<unsigned char>(700, 'x'));
  EXPECT_EQ(members[2].second, std::vector<unsigned char>{'c'});
  const auto before = ReadFileBytes(tar);
  EXPECT_THROW(ReplaceTarMembers(tar, {{"nope.txt", {}}}), Error);
  EXPECT_EQ(ReadFileBytes(tar), before);  // untouched
  EXPECT_FALSE(std::filesystem::exists(PartialPath(tar)));
}

}  // namespace
}  // namespace fa
