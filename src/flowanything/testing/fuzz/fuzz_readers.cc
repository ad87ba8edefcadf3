// fa_fuzz: an in-process, deterministic fuzz loop over every reader of untrusted bytes (flow files
// .flo .pfm .npy KITTI .png, manifest lines via ReadJsonLines + ManifestRecord::FromJson, tar
// shards via ReadTar and via the in-place index IndexTar + ReadFileRange, binary
// PPM/PGM via DecodePnm, and torch .pth checkpoints: the zip (nets/zip.h) and the unpickling
// of data.pkl (nets/pickle.h), both torch-free, stored and deflate entries). Each iteration mutates
// a valid seed file (bit flips, interesting bytes and 32-bit values, insertions, deletions,
// truncation, block copies) and runs the reader. A reader may throw fa::Error (bad input, named);
// anything else (another exception, a crash, and under FLOWANYTHING_SANITIZE=ON any ASan/UBSan
// report) is a finding and makes the exit status 1. Inputs of past findings are kept as
// regressions: each must be rejected with an fa::Error before the loop starts.
//
//   fa_fuzz [--seconds S] [--iterations N] [--seed K]
//           [--reader flo|pfm|npy|kitti|manifest|tar|tarindex|ppm|pgm16|pth|pthz]
#include <unistd.h>
#include <zlib.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "flowanything/dataset/jsonl.h"
#include "flowanything/dataset/manifest_record.h"
#include "flowanything/io/file.h"
#include "flowanything/io/flow_formats.h"
#include "flowanything/io/flow_io.h"
#include "flowanything/io/tar_reader.h"
#include "flowanything/io/tar_writer.h"
#include "flowanything/nets/pickle.h"
#include "flowanything/nets/zip.h"
#include "flowanything/io/pnm.h"
#include "flowanything/util/error.h"

namespace fa {
namespace {

struct Rng {
  uint64_t s;
  uint64_t Next() {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
  }
  size_t Below(size_t n) { return n ? static_cast<size_t>(Next() % n) : 0; }
};

void Mutate(std::vector<unsigned char>& b, Rng& r) {
  static const uint32_t interesting[] = {0u, 1u, 0x7Fu, 0x80u, 0xFFu, 0x7FFFu, 0x8000u, 0xFFFFu, 0x10000u,
                                         0x7FFFFFFFu, 0x80000000u, 0xFFFFFFFFu, 16384u, 16385u, 100000u};
  const int steps = 1 + static_cast<int>(r.Below(4));
  for (int k = 0; k < steps; ++k) {
    switch (r.Below(8)) {
      case 0:
        if (!b.empty()) b[r.Below(b.size())] ^= static_cast<unsigned char>(1u << r.Below(8));
        break;
      case 1:
        if (!b.empty()) b[r.Below(b.size())] = static_cast<unsigned char>(interesting[r.Below(5)]);
        break;
      case 2:
        if (b.size() >= 4) {
          const uint32_t v = interesting[r.Below(sizeof interesting / sizeof *interesting)];
          const size_t at = r.Below(b.size() - 3);
          if (r.Below(2)) std::memcpy(&b[at], &v, 4);
          else for (int i = 0; i < 4; ++i) b[at + i] = static_cast<unsigned char>(v >> (24 - 8 * i));
        }
        break;
      case 3: b.insert(b.begin() + static_cast<long>(r.Below(b.size() + 1)), static_cast<unsigned char>(r.Next())); break;
      case 4:
        if (!b.empty()) b.erase(b.begin() + static_cast<long>(r.Below(b.size())));
        break;
      case 5: b.resize(r.Below(b.size() + 1)); break;
      case 6:
        if (b.size() > 8) {  // copy a block elsewhere
          const size_t from = r.Below(b.size()), to = r.Below(b.size());
          const size_t n = std::min({r.Below(64) + 1, b.size() - from, b.size() - to});
          std::memmove(&b[to], &b[from], n);
        }
        break;
      case 7:
        if (!b.empty()) b[r.Below(b.size())] = static_cast<unsigned char>("0123456789-.eE,:\"{}[]\n \t"[r.Below(24)]);
        break;
    }
  }
}

struct Target {
  std::string name, ext;
  std::vector<unsigned char> seed;
  std::function<void(const std::string& path, const std::vector<unsigned char>& bytes)> run;
  std::vector<std::vector<unsigned char>> must_reject = {};  // inputs of past findings
  long execs = 0, errors = 0, findings = 0;
};

std::vector<unsigned char> Bytes(const std::string& s) { return std::vector<unsigned char>(s.begin(), s.end()); }

// --- tar members written by hand: pax 'x' and GNU 'L' long names, a ustar prefix, a directory ---

void TarHeader(std::vector<unsigned char>& out, const std::string& name, size_t size, char type,
               const std::string& prefix = "") {
  char h[512] = {};
  std::memcpy(h, name.data(), std::min<size_t>(name.size(), 100));
  std::snprintf(h + 100, 8, "%07o", 0644u);
  std::snprintf(h + 108, 8, "%07o", 0u);
  std::snprintf(h + 116, 8, "%07o", 0u);
  std::snprintf(h + 124, 12, "%011zo", size);
  std::snprintf(h + 136, 12, "%011o", 0u);
  h[156] = type;
  std::memcpy(h + 257, "ustar\0" "00", 8);
  std::memcpy(h + 345, prefix.data(), std::min<size_t>(prefix.size(), 155));
  std::memset(h + 148, ' ', 8);
  unsigned sum = 0;
  for (char c : h) sum += static_cast<unsigned char>(c);
  std::snprintf(h + 148, 7, "%06o", sum);
  out.insert(out.end(), h, h + 512);
}

void TarMember(std::vector<unsigned char>& out, const std::string& name, const std::vector<unsigned char>& data,
               char type = '0', const std::string& prefix = "") {
  TarHeader(out, name, data.size(), type, prefix);
  out.insert(out.end(), data.begin(), data.end());
  out.resize((out.size() + 511) / 512 * 512, 0);
}

// A pax record "LEN key=value\n" (LEN counts itself).
std::string PaxRecord(const std::string& key, const std::string& value) {
  const std::string body = " " + key + "=" + value + "\n";
  size_t n = body.size() + 1;
  while (std::to_string(n).size() + body.size() != n) ++n;
  return std::to_string(n) + body;
}

// --- torch checkpoints: our writer's stored layout, and a zip of deflated entries ---------------

void Put16(std::vector<unsigned char>& o, uint32_t v) {
  for (int i = 0; i < 2; ++i) o.push_back(static_cast<unsigned char>(v >> (8 * i)));
}
void Put32(std::vector<unsigned char>& o, uint32_t v) {
  for (int i = 0; i < 4; ++i) o.push_back(static_cast<unsigned char>(v >> (8 * i)));
}

std::vector<unsigned char> DeflateZip(const std::vector<std::pair<std::string, std::string>>& files) {
  std::vector<unsigned char> out, cd;
  for (const auto& [name, data] : files) {
    std::vector<unsigned char> z(compressBound(static_cast<uLong>(data.size())) + 64);
    z_stream s{};
    deflateInit2(&s, 9, Z_DEFLATED, -MAX_WBITS, 8, Z_DEFAULT_STRATEGY);
    s.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
    s.avail_in = static_cast<uInt>(data.size());
    s.next_out = z.data();
    s.avail_out = static_cast<uInt>(z.size());
    deflate(&s, Z_FINISH);
    z.resize(s.total_out);
    deflateEnd(&s);
    const uint32_t crc = static_cast<uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(data.data()), static_cast<uInt>(data.size())));
    const uint32_t offset = static_cast<uint32_t>(out.size());
    for (std::vector<unsigned char>* o : {&out, &cd}) {
      const bool central = o == &cd;
      Put32(*o, central ? 0x02014b50 : 0x04034b50);
      if (central) Put16(*o, 20);  // made by
      for (uint32_t v : {20u, 0u, 8u, 0u, 0u}) Put16(*o, v);  // needed, flags, deflate, time, date
      Put32(*o, crc);
      Put32(*o, static_cast<uint32_t>(z.size()));
      Put32(*o, static_cast<uint32_t>(data.size()));
      Put16(*o, static_cast<uint32_t>(name.size()));
      Put16(*o, 0);  // extra
      if (central) {
        for (int k = 0; k < 3; ++k) Put16(*o, 0);  // comment, disk, internal attributes
        Put32(*o, 0);                              // external attributes
        Put32(*o, offset);
      }
      o->insert(o->end(), name.begin(), name.end());
    }
    out.insert(out.end(), z.begin(), z.end());
  }
  const uint32_t cd_offset = static_cast<uint32_t>(out.size());
  out.insert(out.end(), cd.begin(), cd.end());
  Put32(out, 0x06054b50);
  for (uint32_t v : {0u, 0u, static_cast<uint32_t>(files.size()), static_cast<uint32_t>(files.size())}) Put16(out, v);
  Put32(out, static_cast<uint32_t>(cd.size()));
  Put32(out, cd_offset);
  Put16(out, 0);
  return out;
}

// The files of `torch.save(state_dict)` for a small state dict (two storages, one alias), with
// `pickle` as data.pkl (the real one when empty).
std::vector<std::pair<std::string, std::string>> PthFiles(const std::string& pickle = "") {
  const std::vector<nets::PickledTensor> tensors = {
      {"conv.weight", "FloatStorage", "0", 6, 0, {2, 3}, {3, 1}},
      {"conv.bias", "FloatStorage", "1", 2, 0, {2}, {1}},
      {"alias.weight", "FloatStorage", "0", 6, 3, {3}, {1}},
      {"bn.num_batches_tracked", "LongStorage", "2", 1, 0, {}, {}},
  };
  return {{"archive/data.pkl", pickle.empty() ? nets::PickleStateDict(tensors, {{"", 1}, {"conv", 1}, {"bn", 2}}) : pickle},
          {"archive/byteorder", "little"},
          {"archive/data/0", std::string(24, '\x01')},
          {"archive/data/1", std::string(8, '\x02')},
          {"archive/data/2", std::string(8, '\x03')},
          {"archive/version", "3\n"}};
}

std::vector<unsigned char> StoredPth(const std::string& pickle = "") {
  nets::ZipWriter w("");  // in memory
  for (const auto& [name, data] : PthFiles(pickle)) w.Add(name, data);
  w.Finish();
  return w.bytes();
}

// The torch-free half of nets::ReadPth: the zip, data.pkl unpickled, each tensor's storage record
// read (CRC-checked). CheckpointError is its fa::Error.
void ReadPthTorchFree(const std::string& path) {
  try {
    const std::vector<uint8_t> bytes = nets::ReadFileBytes(path);
    if (!nets::ZipReader::LooksLikeZip(bytes)) throw Error(path + ": not a zip archive");
    const nets::ZipReader zip(bytes, path);
    const nets::ZipReader::Entry* pkl = nullptr;
    std::string stem;
    for (const auto& e : zip.entries()) {
      const size_t slash = e.name.find('/');
      if (slash != std::string::npos && e.name.substr(slash) == "/data.pkl") {
        pkl = &e;
        stem = e.name.substr(0, slash);
      }
    }
    if (!pkl) throw Error(path + ": no data.pkl");
    if (const auto* bo = zip.Find(stem + "/byteorder")) zip.Read(*bo);
    const std::vector<uint8_t> pb = zip.Read(*pkl);
    const nets::PyRef root = nets::Unpickle(std::string_view(reinterpret_cast<const char*>(pb.data()), pb.size()), path);
    if (root->kind != nets::PyValue::Kind::kDict) throw Error(path + ": not a dict");
    for (const auto& [key, value] : root->dict) {
      if (value->kind != nets::PyValue::Kind::kReduced || value->items.empty() ||
          value->items[0]->kind != nets::PyValue::Kind::kPersistentId || value->items[0]->items.empty())
        continue;
      const nets::PyRef& pid = value->items[0]->items[0];
      if (pid->kind != nets::PyValue::Kind::kTuple || pid->items.size() != 5 || pid->items[2]->kind != nets::PyValue::Kind::kString)
        continue;
      if (const auto* rec = zip.Find(stem + "/data/" + pid->items[2]->s)) {
        if (rec->method == 0) zip.View(*rec);
        else zip.Read(*rec);
      }
    }
  } catch (const nets::CheckpointError& e) {
    throw Error(e.what());
  }
}

std::vector<Target> Targets(const std::string& dir) {
  cv::Mat2f flow(7, 9);
  for (int y = 0; y < flow.rows; ++y)
    for (int x = 0; x < flow.cols; ++x) flow(y, x) = cv::Vec2f(0.5f * x - 2, 0.25f * y + 1);
  cv::Mat1b valid(flow.size(), uchar(1));
  valid(2, 3) = 0;
  std::vector<Target> t;
  t.push_back({"flo", ".flo", EncodeFlo(flow, valid), [](const std::string& p, const auto&) { ReadFlowFile(p); }});
  t.push_back({"pfm", ".pfm", EncodePfmFlow(flow, valid), [](const std::string& p, const auto&) { ReadFlowFile(p); }});
  t.push_back({"npy", ".npy", EncodeNpyFlow(flow, valid),
               [](const std::string& p, const std::vector<unsigned char>& b) { DecodeNpyFlow(b, p); }});
  t.push_back({"kitti", ".png", EncodeKittiFlow(flow, valid), [](const std::string& p, const auto&) { ReadFlowFile(p); }});
  {
    const std::string line =
        R"({"id":"a_000","source":"a.png","depth":"a.pfm","depth_kind":"depth","seed":7,"pair":0,"width":9,"height":7,)"
        R"("intrinsics":{"fx":10,"fy":10,"cx":4.5,"cy":3.5},"R":[1,0,0,0,1,0,0,0,1],"t":[0.1,0,0],"planes":64,)"
        R"("disparity_range":[0.1,1],"files":{"img1":"a_000/img1.png","flow":"a_000/flow.flo"},"objects":0,)"
        R"("segments":[{"label":0,"instance":0,"area":63,"R":[1,0,0,0,1,0,0,0,1],"t":[0,0,0]}]})"
        "\n";
    std::string text = line + line;
    t.push_back({"manifest", ".jsonl", std::vector<unsigned char>(text.begin(), text.end()),
                 [](const std::string& p, const auto&) {
                   for (const JsonLine& l : ReadJsonLines(p, JsonLinesMode::kStrict))
                     ManifestRecord::FromJson(l.value, p + ": line " + std::to_string(l.number));
                 }});
  }
  {
    const std::string seed_tar = dir + "/seed.tar";
    {
      TarWriter w(seed_tar);
      w.Add("a_000.img1.png", std::vector<unsigned char>(700, 3));
      w.Add("a_000.flow.flo", EncodeFlo(flow, valid));
      w.Finish();
    }
    t.push_back({"tar", ".tar", ReadFileBytes(seed_tar), [](const std::string& p, const auto&) { ReadTar(p); }});
  }
  {
    // io/tar_reader.h: the member index of a shard, then every member's bytes read in place.
    std::vector<unsigned char> tar;
    TarMember(tar, "a_000.img1.png", std::vector<unsigned char>(700, 3));
    TarMember(tar, "PaxHeaders/a_000", Bytes(PaxRecord("mtime", "0") + PaxRecord("path", "long/pax/name/a_000.flow.flo")), 'x');
    TarMember(tar, "short.flo", EncodeFlo(flow, valid));
    const std::string long_name = std::string(120, 'l') + "/a_001.json";
    TarMember(tar, "././@LongLink", Bytes(long_name + std::string(1, '\0')), 'L');
    TarMember(tar, "truncated-name", Bytes("{\"id\":1}"));
    TarMember(tar, "dir/", {}, '5');
    TarMember(tar, "a_002.json", Bytes("{}"), '0', "prefix/dir");
    tar.resize(tar.size() + 1024, 0);
    t.push_back({"tarindex", ".tar", tar, [](const std::string& p, const auto&) {
                   for (const auto& [name, m] : IndexTar(p)) ReadFileRange(p, m.offset, m.size, 1 << 20, p + ":" + name);
                 }});
  }
  {
    // io/pnm.h (FlyingChairs frames): P6 8-bit with a comment, P5 16-bit.
    std::string ppm = "P6\n# a comment\n9 7\n255\n";
    for (int i = 0; i < 9 * 7 * 3; ++i) ppm.push_back(static_cast<char>(i * 7));
    std::string pgm = "P5 9 7 65535\n";
    for (int i = 0; i < 9 * 7 * 2; ++i) pgm.push_back(static_cast<char>(i * 13));
    const auto decode = [](const std::string& p, const std::vector<unsigned char>& b) { DecodePnm(b, p); };
    t.push_back({"ppm", ".ppm", Bytes(ppm), decode});
    t.push_back({"pgm16", ".pgm", Bytes(pgm), decode});
  }
  {
    // torch .pth: our writer's stored ZIP64 layout, and the same files deflated.
    const std::string pre = "\x80\x02";  // PROTO 2
    // (pieces split so that no hex escape runs into the next opcode; ""s keeps the NUL bytes)
    using namespace std::string_literals;
    const std::vector<std::vector<unsigned char>> bad_pickles = {
        StoredPth(pre + "}q\x00" "h\x00" "b."s),             // a dict that is its own BUILD state (a cycle)
        StoredPth(pre + "]q\x00" "h\x00" "a."s),             // a list appended to itself
        StoredPth(pre + "]q\x00" "h\x00" "\x85" "a."s),      // a list appended the tuple that holds it
        StoredPth(pre + "}q\x00" "K\x01" "h\x00" "s."s),     // a dict set as its own value
        StoredPth(pre + "N" + std::string(200000, '\x85') + "."),  // 200,000 nested tuples
    };
    t.push_back({"pth", ".pth", StoredPth(), [](const std::string& p, const auto&) { ReadPthTorchFree(p); }, bad_pickles});
    t.push_back({"pthz", ".pth", DeflateZip(PthFiles()), [](const std::string& p, const auto&) { ReadPthTorchFree(p); }});
  }
  return t;
}

int Main(int argc, char** argv) {
  double seconds = 10;
  long iterations = -1;
  uint64_t seed = 1;
  std::string only;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--seconds") seconds = std::atof(argv[i + 1]);
    else if (a == "--iterations") iterations = std::atol(argv[i + 1]);
    else if (a == "--seed") seed = std::strtoull(argv[i + 1], nullptr, 10);
    else if (a == "--reader") only = argv[i + 1];
    else {
      std::fprintf(stderr, "usage: fa_fuzz [--seconds S] [--iterations N] [--seed K] [--reader NAME]\n"
                           "readers: flo pfm npy kitti manifest tar tarindex ppm pgm16 pth pthz\n");
      return 2;
    }
  }
  // Inputs go through files (the readers take paths): in memory (/dev/shm) when there is one.
  std::error_code ec;
  const std::filesystem::path base =
      std::filesystem::is_directory("/dev/shm", ec) && ::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : std::filesystem::temp_directory_path();
  const std::string dir = (base / ("fa-fuzz-" + std::to_string(::getpid()))).string();
  std::filesystem::create_directories(dir);
  std::vector<Target> targets = Targets(dir);
  if (!only.empty()) std::erase_if(targets, [&](const Target& t) { return t.name != only; });
  if (targets.empty()) {
    std::fprintf(stderr, "fa_fuzz: no reader named '%s'\n", only.c_str());
    return 2;
  }
  // The seeds themselves must read; the inputs of past findings must be rejected with an fa::Error.
  long regressions = 0;
  for (Target& t : targets) {
    const std::string p = dir + "/seed" + t.ext;
    WriteFileBytes(p, t.seed);
    t.run(p, t.seed);
    for (size_t k = 0; k < t.must_reject.size(); ++k) {
      WriteFileBytes(p, t.must_reject[k]);
      std::string what = "accepted";
      try {
        t.run(p, t.must_reject[k]);
      } catch (const Error&) {
        continue;
      } catch (const std::exception& e) {
        what = std::string("not an fa::Error: ") + e.what();
      }
      ++regressions;
      std::fprintf(stderr, "fa_fuzz: %s: past finding %zu %s\n", t.name.c_str(), k + 1, what.c_str());
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  const double per_target = seconds / static_cast<double>(targets.size());
  for (Target& t : targets) {
    Rng r{seed * 0x9E3779B97F4A7C15ull + std::hash<std::string>()(t.name)};
    const auto start = std::chrono::steady_clock::now();
    const std::string p = dir + "/input" + t.ext;
    for (long i = 0;; ++i) {
      if (iterations >= 0 ? i >= iterations
                          : (i % 64 == 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > per_target))
        break;
      std::vector<unsigned char> b = t.seed;
      Mutate(b, r);
      WriteFileBytes(p, b);
      ++t.execs;
      try {
        t.run(p, b);
      } catch (const Error&) {
        ++t.errors;
      } catch (const std::exception& e) {
        ++t.findings;
        const std::string keep = dir + "/finding-" + t.name + "-" + std::to_string(t.findings) + t.ext;
        WriteFileBytes(keep, b);
        std::fprintf(stderr, "fa_fuzz: %s: not an fa::Error: %s (input kept: %s)\n", t.name.c_str(), e.what(), keep.c_str());
      }
    }
  }
  long findings = regressions;
  std::printf("%-9s %10s %10s %9s\n", "reader", "execs", "rejected", "findings");
  for (const Target& t : targets) {
    std::printf("%-9s %10ld %10ld %9ld\n", t.name.c_str(), t.execs, t.errors, t.findings);
    findings += t.findings;
  }
  std::printf("%.1f s\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  if (findings == 0) std::filesystem::remove_all(dir);
  return findings ? 1 : 0;
}

}  // namespace
}  // namespace fa

int main(int argc, char** argv) { return fa::Main(argc, argv); }
