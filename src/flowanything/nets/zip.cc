#include "flowanything/nets/zip.h"

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <limits>

namespace fa::nets {
namespace {

constexpr uint32_t kLocalSig = 0x04034b50;
constexpr uint32_t kCentralSig = 0x02014b50;
constexpr uint32_t kEocdSig = 0x06054b50;
constexpr uint32_t kZip64EocdSig = 0x06064b50;
constexpr uint32_t kZip64LocatorSig = 0x07064b50;
constexpr uint32_t kDescriptorSig = 0x08074b50;
constexpr uint64_t kAlignment = 64;  // torch's kFieldAlignment

uint32_t Crc32(std::string_view data) {
  uLong crc = crc32(0L, Z_NULL, 0);
  const auto* p = reinterpret_cast<const Bytef*>(data.data());
  size_t left = data.size();
  while (left > 0) {  // crc32 takes uInt lengths
    const uInt chunk = static_cast<uInt>(std::min<size_t>(left, 1u << 30));
    crc = crc32(crc, p, chunk);
    p += chunk;
    left -= chunk;
  }
  return static_cast<uint32_t>(crc);
}

void Put16(std::vector<uint8_t>& o, uint16_t v) {
  o.push_back(static_cast<uint8_t>(v));
  o.push_back(static_cast<uint8_t>(v >> 8));
}
void Put32(std::vector<uint8_t>& o, uint32_t v) {
  for (int i = 0; i < 4; ++i) o.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void Put64(std::vector<uint8_t>& o, uint64_t v) {
  for (int i = 0; i < 8; ++i) o.push_back(static_cast<uint8_t>(v >> (8 * i)));
}

}  // namespace

std::vector<uint8_t> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw CheckpointError(path + ": cannot open file");
  const std::streamoff size = in.tellg();
  if (size < 0) throw CheckpointError(path + ": cannot determine file size");
  std::vector<uint8_t> bytes(static_cast<size_t>(size));
  in.seekg(0);
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), size)) {
    throw CheckpointError(path + ": read error");
  }
  return bytes;
}

// ------------------------------------------------------------------------------------------------
// Reader

namespace {

// Bounds-checked little-endian reads on the file buffer.
class Cursor {
 public:
  Cursor(const std::vector<uint8_t>& b, const std::string& path) : b_(b), path_(path) {}
  void Need(uint64_t off, uint64_t n, const char* what) const {
    if (off > b_.size() || n > b_.size() - off) {
      throw CheckpointError(path_ + ": truncated or corrupt zip (" + what + " at offset " +
                            std::to_string(off) + " runs past the end of the " +
                            std::to_string(b_.size()) + "-byte file)");
    }
  }
  uint16_t U16(uint64_t off) const {
    Need(off, 2, "field");
    return static_cast<uint16_t>(b_[off] | (b_[off + 1] << 8));
  }
  uint32_t U32(uint64_t off) const {
    Need(off, 4, "field");
    uint32_t v = 0;
    for (int i = 3; i >= 0; --i) v = (v << 8) | b_[off + i];
    return v;
  }
  uint64_t U64(uint64_t off) const {
    Need(off, 8, "field");
    uint64_t v = 0;
    for (int i = 7; i >= 0; --i) v = (v << 8) | b_[off + i];
    return v;
  }

 private:
  const std::vector<uint8_t>& b_;
  const std::string& path_;
};

}  // namespace

bool ZipReader::LooksLikeZip(const std::vector<uint8_t>& bytes) {
  return bytes.size() >= 4 && bytes[0] == 'P' && bytes[1] == 'K' && bytes[2] == 3 && bytes[3] == 4;
}

void ZipReader::Fail(const std::string& what) const {
  throw CheckpointError(path_ + ": " + what);
}

ZipReader::ZipReader(const std::vector<uint8_t>& bytes, std::string path)
    : bytes_(bytes), path_(std::move(path)) {
  Cursor c(bytes_, path_);
  const uint64_t size = bytes_.size();
  if (size < 22) Fail("not a zip archive (too short: " + std::to_string(size) + " bytes)");
  // End of central directory: scan back over a possible comment (at most 65535 bytes).
  uint64_t eocd = std::numeric_limits<uint64_t>::max();
  const uint64_t lowest = size >= 22 + 65535 ? size - 22 - 65535 : 0;
  for (uint64_t p = size - 22 + 1; p-- > lowest;) {
    if (c.U32(p) == kEocdSig && p + 22 + c.U16(p + 20) == size) {
      eocd = p;
      break;
    }
  }
  if (eocd == std::numeric_limits<uint64_t>::max()) {
    Fail("not a zip archive or truncated (no end-of-central-directory record)");
  }
  uint64_t count = c.U16(eocd + 10);
  uint64_t cd_size = c.U32(eocd + 12);
  uint64_t cd_offset = c.U32(eocd + 16);
  if (c.U16(eocd + 4) != 0 || c.U16(eocd + 6) != 0) Fail("multi-disk zip archives are not supported");
  // ZIP64: a locator right before the EOCD points at the ZIP64 EOCD record.
  if (eocd >= 20 && c.U32(eocd - 20) == kZip64LocatorSig) {
    const uint64_t z = c.U64(eocd - 20 + 8);
    c.Need(z, 56, "ZIP64 end of central directory");
    if (c.U32(z) != kZip64EocdSig) Fail("corrupt zip (bad ZIP64 end-of-central-directory signature)");
    count = c.U64(z + 32);
    cd_size = c.U64(z + 40);
    cd_offset = c.U64(z + 48);
  } else if (count == 0xFFFF || cd_size == 0xFFFFFFFF || cd_offset == 0xFFFFFFFF) {
    Fail("corrupt zip (ZIP64 sizes without a ZIP64 locator)");
  }
  c.Need(cd_offset, cd_size, "central directory");
  if (count > cd_size / 46) Fail("corrupt zip (central directory too small for its entry count)");
  entries_.reserve(static_cast<size_t>(count));
  uint64_t p = cd_offset;
  const uint64_t cd_end = cd_offset + cd_size;
  for (uint64_t i = 0; i < count; ++i) {
    if (p + 46 > cd_end) Fail("corrupt zip (central directory entry past its end)");
    if (c.U32(p) != kCentralSig) Fail("corrupt zip (bad central directory signature)");
    const uint16_t flags = c.U16(p + 8);
    Entry e;
    e.method = c.U16(p + 10);
    e.crc32 = c.U32(p + 16);
    e.compressed_size = c.U32(p + 20);
    e.uncompressed_size = c.U32(p + 24);
    const uint16_t name_len = c.U16(p + 28);
    const uint16_t extra_len = c.U16(p + 30);
    const uint16_t comment_len = c.U16(p + 32);
    e.local_header_offset = c.U32(p + 42);
    if (p + 46 + name_len + extra_len + comment_len > cd_end) {
      Fail("corrupt zip (central directory entry past its end)");
    }
    e.name.assign(reinterpret_cast<const char*>(bytes_.data() + p + 46), name_len);
    if (flags & 1u) Fail("encrypted zip entry '" + e.name + "' is not supported");
    // ZIP64 extended information extra field.
    uint64_t x = p + 46 + name_len;
    const uint64_t x_end = x + extra_len;
    while (x + 4 <= x_end) {
      const uint16_t id = c.U16(x);
      const uint16_t len = c.U16(x + 2);
      if (x + 4 + len > x_end) Fail("corrupt zip (extra field of '" + e.name + "' past its end)");
      if (id == 0x0001) {
        uint64_t q = x + 4;
        const uint64_t q_end = q + len;
        auto take = [&](uint64_t& field) {
          if (q + 8 > q_end) Fail("corrupt zip (short ZIP64 field in '" + e.name + "')");
          field = c.U64(q);
          q += 8;
        };
        if (e.uncompressed_size == 0xFFFFFFFF) take(e.uncompressed_size);
        if (e.compressed_size == 0xFFFFFFFF) take(e.compressed_size);
        if (e.local_header_offset == 0xFFFFFFFF) take(e.local_header_offset);
      }
      x += 4 + len;
    }
    if (e.method != 0 && e.method != 8) {
      Fail("zip entry '" + e.name + "' uses unsupported compression method " +
           std::to_string(e.method));
    }
    if (e.method == 0 && e.compressed_size != e.uncompressed_size) {
      Fail("corrupt zip (stored entry '" + e.name + "' has different sizes)");
    }
    // Validate the local header and the data range now, so later reads cannot run off the end.
    c.Need(DataOffset(e), e.compressed_size, ("data of '" + e.name + "'").c_str());
    entries_.push_back(std::move(e));
    p += 46 + name_len + extra_len + comment_len;
  }
}

uint64_t ZipReader::DataOffset(const Entry& e) const {
  Cursor c(bytes_, path_);
  c.Need(e.local_header_offset, 30, "local file header");
  if (c.U32(e.local_header_offset) != kLocalSig) {
    Fail("corrupt zip (bad local header signature for '" + e.name + "')");
  }
  const uint16_t name_len = c.U16(e.local_header_offset + 26);
  const uint16_t extra_len = c.U16(e.local_header_offset + 28);
  return e.local_header_offset + 30 + name_len + extra_len;
}

const ZipReader::Entry* ZipReader::Find(std::string_view name) const {
  for (const auto& e : entries_) {
    if (e.name == name) return &e;
  }
  return nullptr;
}

std::string_view ZipReader::View(const Entry& e) const {
  if (e.method != 0) Fail("zip entry '" + e.name + "' is compressed; cannot view it in place");
  const uint64_t off = DataOffset(e);
  Cursor(bytes_, path_).Need(off, e.compressed_size, "entry data");
  std::string_view v(reinterpret_cast<const char*>(bytes_.data() + off),
                     static_cast<size_t>(e.compressed_size));
  if (Crc32(v) != e.crc32) Fail("corrupt zip (CRC-32 mismatch in '" + e.name + "')");
  return v;
}

std::vector<uint8_t> ZipReader::Read(const Entry& e) const {
  if (e.method == 0) {
    const std::string_view v = View(e);
    return std::vector<uint8_t>(v.begin(), v.end());
  }
  const uint64_t off = DataOffset(e);
  Cursor(bytes_, path_).Need(off, e.compressed_size, "entry data");
  // A deflate stream expands at most ~1032x; reject absurd declared sizes before allocating.
  if (e.uncompressed_size > e.compressed_size * 1040 + 1024) {
    Fail("corrupt zip (implausible uncompressed size of '" + e.name + "')");
  }
  std::vector<uint8_t> out(static_cast<size_t>(e.uncompressed_size));
  z_stream s{};
  if (inflateInit2(&s, -MAX_WBITS) != Z_OK) Fail("zlib inflateInit2 failed");
  const uint8_t* src = bytes_.data() + off;
  uint64_t src_left = e.compressed_size;
  uint64_t dst_done = 0;
  int rc = Z_OK;
  while (rc == Z_OK) {
    const uInt in_chunk = static_cast<uInt>(std::min<uint64_t>(src_left, 1u << 30));
    const uInt out_chunk = static_cast<uInt>(std::min<uint64_t>(out.size() - dst_done, 1u << 30));
    s.next_in = const_cast<Bytef*>(src);
    s.avail_in = in_chunk;
    s.next_out = out.data() + dst_done;
    s.avail_out = out_chunk;
    rc = inflate(&s, Z_NO_FLUSH);
    src += in_chunk - s.avail_in;
    src_left -= in_chunk - s.avail_in;
    dst_done += out_chunk - s.avail_out;
    if (rc == Z_OK && in_chunk == s.avail_in && out_chunk == s.avail_out) rc = Z_BUF_ERROR;
  }
  inflateEnd(&s);
  if (rc != Z_STREAM_END || dst_done != out.size()) {
    Fail("corrupt zip (bad deflate data in '" + e.name + "')");
  }
  const std::string_view v(reinterpret_cast<const char*>(out.data()), out.size());
  if (Crc32(v) != e.crc32) Fail("corrupt zip (CRC-32 mismatch in '" + e.name + "')");
  return out;
}

// ------------------------------------------------------------------------------------------------
// Writer

ZipWriter::ZipWriter(std::string path) : path_(std::move(path)) {}

void ZipWriter::Add(const std::string& name, std::string_view data) {
  if (name.size() > 0xFFFF) throw CheckpointError(path_ + ": zip entry name too long");
  const uint64_t offset = out_.size();
  // Data starts at the next multiple of 64 after the header, the name and the 4-byte "FB" field
  // header (the padding may be empty, the field is always there).
  const uint64_t start = offset + 30 + name.size() + 4;
  const uint64_t pad = (kAlignment - start % kAlignment) % kAlignment;
  const uint32_t crc = Crc32(data);
  Put32(out_, kLocalSig);
  Put16(out_, 0);       // version needed (miniz writes 0)
  Put16(out_, 0x0808);  // bit 3: data descriptor follows, bit 11: UTF-8 name
  Put16(out_, 0);       // stored
  Put16(out_, 0);       // time
  Put16(out_, 0);       // date
  Put32(out_, 0);       // crc (in the descriptor)
  Put32(out_, 0);       // compressed size (in the descriptor)
  Put32(out_, 0);       // uncompressed size (in the descriptor)
  Put16(out_, static_cast<uint16_t>(name.size()));
  Put16(out_, static_cast<uint16_t>(4 + pad));
  out_.insert(out_.end(), name.begin(), name.end());
  out_.push_back('F');
  out_.push_back('B');
  Put16(out_, static_cast<uint16_t>(pad));
  out_.insert(out_.end(), pad, 'Z');
  out_.insert(out_.end(), data.begin(), data.end());
  if (data.size() > 0xFFFFFFFFu || out_.size() > 0xFFFFFFFFu) {
    throw CheckpointError(path_ + ": checkpoints of 4 GiB or more are not supported by this writer");
  }
  Put32(out_, kDescriptorSig);
  Put32(out_, crc);
  Put32(out_, static_cast<uint32_t>(data.size()));
  Put32(out_, static_cast<uint32_t>(data.size()));
  records_.push_back({name, offset, data.size(), crc});
}

void ZipWriter::Finish() {
  const uint64_t cd_offset = out_.size();
  for (const auto& r : records_) {
    Put32(out_, kCentralSig);
    Put16(out_, 0);  // version made by
    Put16(out_, 0);  // version needed
    Put16(out_, 0x0808);
    Put16(out_, 0);  // stored
    Put16(out_, 0);  // time
    Put16(out_, 0);  // date
    Put32(out_, r.crc);
    Put32(out_, static_cast<uint32_t>(r.size));
    Put32(out_, static_cast<uint32_t>(r.size));
    Put16(out_, static_cast<uint16_t>(r.name.size()));
    Put16(out_, 0);  // extra
    Put16(out_, 0);  // comment
    Put16(out_, 0);  // disk
    Put16(out_, 0);  // internal attributes
    Put32(out_, 0);  // external attributes
    Put32(out_, static_cast<uint32_t>(r.offset));
    out_.insert(out_.end(), r.name.begin(), r.name.end());
  }
  const uint64_t cd_size = out_.size() - cd_offset;
  const uint64_t z64 = out_.size();
  const uint64_t n = records_.size();
  Put32(out_, kZip64EocdSig);
  Put64(out_, 44);
  Put16(out_, 0x031e);  // made by (as torch writes)
  Put16(out_, 0x002d);  // needed: 4.5
  Put32(out_, 0);
  Put32(out_, 0);
  Put64(out_, n);
  Put64(out_, n);
  Put64(out_, cd_size);
  Put64(out_, cd_offset);
  Put32(out_, kZip64LocatorSig);
  Put32(out_, 0);
  Put64(out_, z64);
  Put32(out_, 1);
  Put32(out_, kEocdSig);
  Put16(out_, 0);
  Put16(out_, 0);
  Put16(out_, static_cast<uint16_t>(std::min<uint64_t>(n, 0xFFFF)));
  Put16(out_, static_cast<uint16_t>(std::min<uint64_t>(n, 0xFFFF)));
  Put32(out_, static_cast<uint32_t>(cd_size));
  Put32(out_, static_cast<uint32_t>(cd_offset));
  Put16(out_, 0);
  if (out_.size() > 0xFFFFFFFFu) {
    throw CheckpointError(path_ + ": checkpoints of 4 GiB or more are not supported by this writer");
  }
  if (path_.empty()) return;  // in-memory use
  std::ofstream f(path_, std::ios::binary | std::ios::trunc);
  if (!f) throw CheckpointError(path_ + ": cannot create file");
  f.write(reinterpret_cast<const char*>(out_.data()), static_cast<std::streamsize>(out_.size()));
  if (!f) throw CheckpointError(path_ + ": write error");
}

}  // namespace fa::nets
