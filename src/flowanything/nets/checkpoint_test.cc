// Checkpoint reader/writer: the reference .pth and .safetensors files, round trips, and the error
// cases (missing/extra/mis-shaped keys, truncated, corrupted and non-checkpoint files).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <fstream>
#include <random>

#include <zlib.h>

#include "flowanything/nets/checkpoint.h"
#include "flowanything/nets/flow_net.h"
#include "flowanything/nets/pickle.h"
#include "flowanything/nets/test_support.h"

namespace fa::nets {
namespace {

using testing::RefWeights;
using testing::TempDir;

void WriteBytes(const std::string& path, const std::vector<uint8_t>& b) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

void ExpectSameDicts(const StateDict& a, const StateDict& b) {
  ASSERT_EQ(a.entries.size(), b.entries.size());
  for (size_t i = 0; i < a.entries.size(); ++i) {
    EXPECT_EQ(a.entries[i].first, b.entries[i].first);
    EXPECT_EQ(a.entries[i].second.scalar_type(), b.entries[i].second.scalar_type()) << a.entries[i].first;
    EXPECT_TRUE(torch::equal(a.entries[i].second, b.entries[i].second)) << a.entries[i].first;
  }
}

// Expects CheckpointError whose message contains the file path and every `needles`.
template <typename F>
void ExpectCheckpointError(F&& f, const std::string& path, const std::vector<std::string>& needles = {}) {
  try {
    f();
    ADD_FAILURE() << "no exception for " << path;
  } catch (const CheckpointError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    for (const auto& n : needles) EXPECT_NE(msg.find(n), std::string::npos) << "'" << n << "' not in: " << msg;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type for " << path << ": " << e.what();
  }
}

TEST(Checkpoint, ReadsReferencePthFiles) {
  FA_REQUIRE_REF();
  const StateDict small = ReadCheckpoint(RefWeights("raft_small_seed0.pth"));
  EXPECT_EQ(small.entries.size(), 106u);
  EXPECT_EQ(small.entries.front().first, "module.fnet.conv1.weight");
  EXPECT_EQ(small.metadata.size(), 144u);
  const StateDict full = ReadCheckpoint(RefWeights("raft_full_seed0.pth"));
  ASSERT_EQ(full.entries.size(), 179u);
  const auto* a = full.Find("module.cnet.layer3.0.norm3.running_var");
  const auto* b = full.Find("module.cnet.layer3.0.downsample.1.running_var");
  ASSERT_TRUE(a && b);
  EXPECT_TRUE(a->is_alias_of(*b));  // aliases share one storage, as in the file
  const auto* nbt = full.Find("module.cnet.norm1.num_batches_tracked");
  ASSERT_TRUE(nbt);
  EXPECT_EQ(nbt->dim(), 0);
  EXPECT_EQ(nbt->scalar_type(), torch::kInt64);
  EXPECT_EQ(nbt->item<int64_t>(), 1000);
}

TEST(Checkpoint, SafetensorsMatchesPthWithAliasesRestored) {
  FA_REQUIRE_REF();
  const StateDict pth = ReadCheckpoint(RefWeights("sea_raft_S_seed0.pth"));
  const StateDict st = ReadCheckpoint(RefWeights("sea_raft_S_seed0.safetensors"));
  EXPECT_EQ(pth.entries.size(), 276u);
  ASSERT_EQ(st.entries.size(), 276u);  // 256 stored + 20 restored aliases
  for (const auto& [name, t] : pth.entries) {
    const torch::Tensor* o = st.Find(name);
    ASSERT_TRUE(o) << name;
    EXPECT_TRUE(torch::equal(*o, t)) << name;
  }
  EXPECT_TRUE(st.Find("fnet.layer2.0.downsample.1.weight")->is_alias_of(*st.Find("fnet.layer2.0.bn3.weight")));
}

TEST(Checkpoint, RewritingReferenceFilesIsByteIdentical) {
  FA_REQUIRE_REF();
  for (const std::string file : {"raft_small_seed0.pth", "raft_full_seed0.pth", "sea_raft_S_seed0.pth"}) {
    const std::string path = RefWeights(file);
    const std::vector<uint8_t> original = ReadFileBytes(path);
    const std::vector<uint8_t> ours = PthBytes(ReadPth(path), std::filesystem::path(path).stem().string());
    EXPECT_EQ(ours.size(), original.size()) << file;
    EXPECT_TRUE(ours == original) << file << ": rewritten bytes differ";
  }
  const std::string st = RefWeights("sea_raft_S_seed0.safetensors");
  const std::string out = (TempDir() / "rewritten.safetensors").string();
  WriteSafetensors(ReadSafetensors(st), out);
  EXPECT_TRUE(ReadFileBytes(out) == ReadFileBytes(st)) << "rewritten safetensors differ";
}

// A zip with deflate-compressed entries and a classic (non-ZIP64) end record, as other writers
// (Python's zipfile, `zip`) produce: the reader must give the same state dict.
std::vector<uint8_t> DeflatedCopy(const std::vector<uint8_t>& original, const std::string& path) {
  const ZipReader in(original, path);
  std::vector<uint8_t> out, central;
  auto put = [](std::vector<uint8_t>& o, uint64_t v, int n) {
    for (int i = 0; i < n; ++i) o.push_back(static_cast<uint8_t>(v >> (8 * i)));
  };
  for (const auto& e : in.entries()) {
    const std::vector<uint8_t> data = in.Read(e);
    z_stream s{};
    EXPECT_EQ(deflateInit2(&s, 6, Z_DEFLATED, -MAX_WBITS, 8, Z_DEFAULT_STRATEGY), Z_OK);
    std::vector<uint8_t> comp(deflateBound(&s, data.size()) + 16);
    s.next_in = const_cast<Bytef*>(data.data());
    s.avail_in = static_cast<uInt>(data.size());
    s.next_out = comp.data();
    s.avail_out = static_cast<uInt>(comp.size());
    EXPECT_EQ(deflate(&s, Z_FINISH), Z_STREAM_END);
    comp.resize(s.total_out);
    deflateEnd(&s);
    const uint32_t crc = static_cast<uint32_t>(crc32(0, data.data(), static_cast<uInt>(data.size())));
    const uint64_t offset = out.size();
    put(out, 0x04034b50, 4); put(out, 20, 2); put(out, 0, 2); put(out, 8, 2); put(out, 0, 4);
    put(out, crc, 4); put(out, comp.size(), 4); put(out, data.size(), 4);
    put(out, e.name.size(), 2); put(out, 0, 2);
    out.insert(out.end(), e.name.begin(), e.name.end());
    out.insert(out.end(), comp.begin(), comp.end());
    put(central, 0x02014b50, 4); put(central, 20, 2); put(central, 20, 2); put(central, 0, 2); put(central, 8, 2);
    put(central, 0, 4); put(central, crc, 4); put(central, comp.size(), 4); put(central, data.size(), 4);
    put(central, e.name.size(), 2); put(central, 0, 2); put(central, 0, 2); put(central, 0, 2); put(central, 0, 2);
    put(central, 0, 4); put(central, offset, 4);
    central.insert(central.end(), e.name.begin(), e.name.end());
  }
  const uint64_t cd_offset = out.size();
  out.insert(out.end(), central.begin(), central.end());
  put(out, 0x06054b50, 4); put(out, 0, 2); put(out, 0, 2);
  put(out, in.entries().size(), 2); put(out, in.entries().size(), 2);
  put(out, central.size(), 4); put(out, cd_offset, 4); put(out, 0, 2);
  return out;
}

TEST(Checkpoint, ReadsDeflatedZip) {
  FA_REQUIRE_REF();
  const std::string src = RefWeights("raft_small_seed0.pth");
  const std::string path = (TempDir() / "deflated.pth").string();
  WriteBytes(path, DeflatedCopy(ReadFileBytes(src), src));
  EXPECT_LT(std::filesystem::file_size(path), std::filesystem::file_size(src));
  ExpectSameDicts(ReadPth(src), ReadCheckpoint(path));
}

StateDict MixedDict() {
  torch::manual_seed(3);
  StateDict sd;
  const auto w = torch::randn({4, 3, 2, 2});
  sd.entries.emplace_back("a.weight", w);
  sd.entries.emplace_back("a.alias", w);  // shares storage
  sd.entries.emplace_back("b.half", torch::randn({5}).to(torch::kFloat16));
  sd.entries.emplace_back("b.double", torch::randn({2, 2}, torch::kFloat64));
  sd.entries.emplace_back("c.count", torch::scalar_tensor(static_cast<int64_t>(123456789012), torch::kInt64));
  sd.entries.emplace_back("c.neg", torch::tensor(std::vector<int64_t>{-5, 70000, -2147483649}));
  sd.entries.emplace_back("d.int", torch::arange(6, torch::kInt32).view({2, 3}));
  sd.entries.emplace_back("d.bool", torch::tensor({true, false, true}));
  sd.entries.emplace_back("e.view", w.select(1, 1));  // non-contiguous view of the same storage
  sd.metadata = {{"", 1}, {"a", 2}};
  return sd;
}

TEST(Checkpoint, PthRoundTrip) {
  const StateDict sd = MixedDict();
  const std::string path = (TempDir() / "mixed.pth").string();
  WritePth(sd, path);
  const StateDict back = ReadCheckpoint(path);
  ExpectSameDicts(sd, back);
  EXPECT_TRUE(back.Find("a.alias")->is_alias_of(*back.Find("a.weight")));
  EXPECT_TRUE(back.Find("e.view")->is_alias_of(*back.Find("a.weight")));
  EXPECT_EQ(back.metadata, sd.metadata);
}

TEST(Checkpoint, SafetensorsRoundTrip) {
  const StateDict sd = MixedDict();
  const std::string path = (TempDir() / "mixed.safetensors").string();
  WriteSafetensors(sd, path);
  const StateDict back = ReadCheckpoint(path);
  ASSERT_EQ(back.entries.size(), sd.entries.size());
  for (const auto& [name, t] : sd.entries) {
    const torch::Tensor* o = back.Find(name);
    ASSERT_TRUE(o) << name;
    EXPECT_TRUE(torch::equal(*o, t)) << name;
  }
  EXPECT_TRUE(back.Find("a.alias")->is_alias_of(*back.Find("a.weight")));
}

TEST(Checkpoint, ModelSaveLoadRoundTrip) {
  for (const char* name : {"raft", "sea-raft-s"}) {
    auto a = MakeFlowNet(name);
    auto b = MakeFlowNet(name);
    for (const char* ext : {".pth", ".safetensors"}) {
      const std::string path = (TempDir() / (std::string(name) + ext)).string();
      SaveWeights(*a, path);
      LoadWeights(*b, path);
      ExpectSameDicts(ModuleStateDict(*a), ModuleStateDict(*b));
    }
  }
}

// Weights saved from the test device are the CPU's file byte for byte (aliased SEA-RAFT storages
// included): checkpoints are the same files on every device. On the CPU this is the identity; it
// is a check when FA_TEST_DEVICE names a GPU (tools/device/cuda_check.sh).
TEST(Checkpoint, SavedFromTheTestDeviceAreTheCpuFiles) {
  for (const char* name : {"raft-small", "sea-raft-s"}) {
    torch::manual_seed(3);
    auto net = MakeFlowNet(name);
    // The same file name: a .pth records its stem as the archive name.
    std::filesystem::create_directories(TempDir() / "cpu");
    std::filesystem::create_directories(TempDir() / "dev");
    const std::string cpu = (TempDir() / "cpu" / (std::string(name) + ".pth")).string();
    const std::string dev = (TempDir() / "dev" / (std::string(name) + ".pth")).string();
    SaveWeights(*net, cpu);
    net->to(testing::TestDevice());
    SaveWeights(*net, dev);
    EXPECT_TRUE(ReadFileBytes(cpu) == ReadFileBytes(dev)) << name << " on " << testing::TestDevice().str();
  }
}

// Missing key, extra key, wrong shape: one error naming the file and the keys.
TEST(Checkpoint, LoadErrorsNameFileAndKeys) {
  auto net = MakeFlowNet("raft-small");
  StateDict sd = ModuleStateDict(*net);
  {
    StateDict s = sd;
    s.entries.erase(s.entries.begin() + 3);
    const std::string missing = sd.entries[3].first;
    const std::string path = (TempDir() / "missing.pth").string();
    WritePth(s, path);
    ExpectCheckpointError([&] { LoadWeights(*net, path); }, path, {"missing keys", missing});
  }
  {
    StateDict s = sd;
    s.entries.emplace_back("update_block.extra.weight", torch::zeros({3}));
    const std::string path = (TempDir() / "extra.safetensors").string();
    WriteSafetensors(s, path);
    ExpectCheckpointError([&] { LoadWeights(*net, path); }, path, {"unexpected keys", "update_block.extra.weight"});
  }
  {
    StateDict s = sd;
    s.entries[0].second = torch::zeros({32, 3, 5, 5});
    const std::string path = (TempDir() / "shape.pth").string();
    WritePth(s, path);
    ExpectCheckpointError([&] { LoadWeights(*net, path); }, path,
                          {"wrong shapes", sd.entries[0].first, "expected [32, 3, 7, 7], found [32, 3, 5, 5]"});
  }
  {  // all three at once: still one error listing everything
    StateDict s = sd;
    const std::string missing = s.entries[5].first;
    s.entries.erase(s.entries.begin() + 5);
    s.entries.emplace_back("zzz", torch::zeros({1}));
    s.entries[1].second = torch::zeros({7});
    const std::string path = (TempDir() / "all.pth").string();
    WritePth(s, path);
    ExpectCheckpointError([&] { LoadWeights(*net, path); }, path, {missing, "zzz", "found [7]"});
  }
  {  // "module." prefixes are accepted (and needed by nothing else)
    StateDict s = sd;
    for (auto& e : s.entries) e.first = "module." + e.first;
    const std::string path = (TempDir() / "prefixed.pth").string();
    WritePth(s, path);
    EXPECT_NO_THROW(LoadWeights(*net, path));
  }
}

TEST(Checkpoint, NotACheckpoint) {
  const std::string text = (TempDir() / "notes.pth").string();
  {
    std::ofstream f(text);
    f << "this is not a checkpoint\n";
  }
  ExpectCheckpointError([&] { ReadCheckpoint(text); }, text);
  const std::string empty = (TempDir() / "empty.safetensors").string();
  { std::ofstream f(empty); }
  ExpectCheckpointError([&] { ReadCheckpoint(empty); }, empty);
  const std::string none = (TempDir() / "does_not_exist.pth").string();
  ExpectCheckpointError([&] { ReadCheckpoint(none); }, none, {"cannot open"});
  // A zip that is not a torch checkpoint.
  ZipWriter z("");
  z.Add("hello.txt", "hi");
  z.Finish();
  const std::string zip = (TempDir() / "other.zip").string();
  WriteBytes(zip, z.bytes());
  ExpectCheckpointError([&] { ReadCheckpoint(zip); }, zip, {"data.pkl"});
  // A pickle calling a global outside the whitelist.
  const std::string evil = (TempDir() / "evil.pth").string();
  ZipWriter e("");
  static const char kEvil[] = "\x80\x02" "cos\nsystem\n" "X\x02\x00\x00\x00" "id" "\x85R.";
  e.Add("evil/data.pkl", std::string(kEvil, sizeof kEvil - 1));
  e.Finish();
  WriteBytes(evil, e.bytes());
  ExpectCheckpointError([&] { ReadCheckpoint(evil); }, evil, {"os.system"});
}

// Sizes, strides and storage lengths whose products overflow 64 bits (the file's numbers): an
// error naming the file, not a wrapped bounds check (undefined behaviour) and a torch error later.
TEST(Checkpoint, OverflowingSizesAreErrors) {
  const int64_t big = int64_t{1} << 40;  // the largest size or stride IntTuple accepts
  struct Case {
    PickledTensor tensor;
    size_t bytes;  // of the storage record
    std::string needle;
  };
  const std::vector<Case> cases = {
      {{"w", "FloatStorage", "0", 6, 0, {big, big}, {big, big}}, 24, "view runs past the end"},
      {{"w", "FloatStorage", "0", 6, 0, {big, big, 2}, {big, big, big}}, 24, "view runs past the end"},
      {{"w", "FloatStorage", "0", int64_t{1} << 62, 0, {1}, {1}}, 0, "expected 4611686018427387904 x 4"},
  };
  for (size_t k = 0; k < cases.size(); ++k) {
    ZipWriter z("");
    z.Add("archive/data.pkl", PickleStateDict({cases[k].tensor}, {}));
    z.Add("archive/data/0", std::string(cases[k].bytes, '\0'));
    z.Add("archive/version", "3\n");
    z.Finish();
    const std::string path = (TempDir() / ("overflow" + std::to_string(k) + ".pth")).string();
    WriteBytes(path, z.bytes());
    ExpectCheckpointError([&] { ReadCheckpoint(path); }, path, {cases[k].needle});
  }
}

// Truncations and byte flips: always a CheckpointError naming the file (or, for a flip the
// format cannot detect, a successful read) and never a crash.
TEST(Checkpoint, TruncatedAndCorruptedFiles) {
  auto net = MakeFlowNet("raft-small");
  const std::string pth = (TempDir() / "good.pth").string();
  const std::string st = (TempDir() / "good.safetensors").string();
  SaveWeights(*net, pth);
  SaveWeights(*net, st);
  std::mt19937 rng(7);
  for (const std::string& src : {pth, st}) {
    const std::vector<uint8_t> good = ReadFileBytes(src);
    const std::string bad = src + ".bad";
    for (double frac : {0.0, 0.0001, 0.01, 0.3, 0.5, 0.9, 0.999}) {
      std::vector<uint8_t> cut(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(good.size() * frac));
      WriteBytes(bad, cut);
      ExpectCheckpointError([&] { LoadWeights(*net, bad); }, bad);
    }
    for (size_t tail : {1, 10, 22, 60, 100}) {  // end records cut off
      std::vector<uint8_t> cut(good.begin(), good.end() - static_cast<std::ptrdiff_t>(tail));
      WriteBytes(bad, cut);
      ExpectCheckpointError([&] { LoadWeights(*net, bad); }, bad);
    }
    int errors = 0;
    for (int trial = 0; trial < 60; ++trial) {
      std::vector<uint8_t> flipped = good;
      // Flips concentrated in the structure (headers, pickle, directory) plus some in the data.
      const size_t pos = trial % 3 == 0 ? rng() % flipped.size()
                         : trial % 3 == 1 ? rng() % std::min<size_t>(flipped.size(), 30000)
                                          : flipped.size() - 1 - rng() % std::min<size_t>(flipped.size(), 12000);
      flipped[pos] ^= static_cast<uint8_t>(1u << (rng() % 8));
      WriteBytes(bad, flipped);
      try {
        LoadWeights(*net, bad);
      } catch (const CheckpointError& e) {
        ++errors;
        EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
      } catch (const std::exception& e) {
        ADD_FAILURE() << "byte flip at " << pos << " gave a non-checkpoint error: " << e.what();
      }
    }
    std::printf("[fuzz] %s: %d of 60 byte flips detected\n", src.c_str(), errors);
    EXPECT_GT(errors, 0);
  }
}

}  // namespace
}  // namespace fa::nets
