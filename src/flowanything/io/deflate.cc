#include "flowanything/io/deflate.h"

#include <libdeflate.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace fa {
namespace {

constexpr size_t kBlockBytes = size_t(1) << 17;  // input bytes per Huffman table
constexpr int kMinRun = 4;                        // shorter runs are cheaper as literals
constexpr int kMaxMatch = 258;
constexpr int kLitLenCodes = 286, kCodeLengthCodes = 19;

// RFC 1951 3.2.5: length 3..258 -> symbol 257..285 with extra bits.
struct LengthCode {
  uint16_t symbol;
  uint8_t extra_bits;
  uint16_t extra;
};
struct LengthTable {
  std::array<LengthCode, kMaxMatch + 1> of{};
  LengthTable() {
    static const int base[29] = {3,  4,  5,  6,  7,  8,  9,  10, 11,  13,  15,  17,  19,  23, 27,
                                 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258};
    static const int bits[29] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
    for (int s = 0; s < 29; ++s) {
      const int end = s == 28 ? 259 : base[s + 1];
      for (int len = base[s]; len < end && len <= kMaxMatch; ++len)
        of[len] = {static_cast<uint16_t>(257 + s), static_cast<uint8_t>(bits[s]), static_cast<uint16_t>(len - base[s])};
    }
  }
};
const LengthTable& Lengths() {
  static const LengthTable t;
  return t;
}

// The first p >= max(i, 1) with p + kMinRun <= end where d[p .. p + kMinRun - 1] all repeat
// d[p - 1] (a run starts there), or end if there is none.
inline size_t NextRunStart(const unsigned char* d, size_t i, size_t end) {
  static_assert(kMinRun == 4);
  i = std::max<size_t>(i, 1);
#if defined(__SSE2__)
  // 16 positions at a time: bit j of eq says d[i + j] == d[i + j - 1], so a run starts at i + j
  // where bits j .. j + 3 are all set (j <= 12 keeps them within the 16).
  for (; i + 16 <= end; i += 13) {
    const __m128i before = _mm_loadu_si128(reinterpret_cast<const __m128i*>(d + i - 1));
    const __m128i at = _mm_loadu_si128(reinterpret_cast<const __m128i*>(d + i));
    const uint32_t eq = static_cast<uint32_t>(_mm_movemask_epi8(_mm_cmpeq_epi8(before, at)));
    const uint32_t start = eq & (eq >> 1) & (eq >> 2) & (eq >> 3) & 0x1fffu;
    if (start) return i + std::countr_zero(start);
  }
#endif
  for (; i + kMinRun <= end; ++i) {
    uint32_t four;
    std::memcpy(&four, d + i, 4);
    if (four == d[i - 1] * 0x01010101u) return i;
  }
  return end;
}

// How many of p[0, max) repeat c from the start, given that the first kMinRun do (max >= kMinRun).
inline size_t RunLength(const unsigned char* p, size_t max, unsigned char c) {
  size_t len = kMinRun;
#if defined(__SSE2__)
  const __m128i cc = _mm_set1_epi8(static_cast<char>(c));
  for (; len + 16 <= max; len += 16) {
    const __m128i at = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + len));
    const uint32_t differ = ~static_cast<uint32_t>(_mm_movemask_epi8(_mm_cmpeq_epi8(at, cc))) & 0xffffu;
    if (differ) return len + std::countr_zero(differ);
  }
#endif
  while (len < max && p[len] == c) ++len;
  return len;
}

// Cuts data[begin, end) into literals and runs (a match at distance 1 repeats the byte before):
// literals(pointer, count) for each stretch of literals, run(length) for each run. Matches may
// reach back into the previous block (the window is the whole stream so far).
template <class Literals, class Run>
inline void Tokenize(const unsigned char* d, size_t begin, size_t end, Literals&& literals, Run&& run) {
  size_t i = begin;
  while (i < end) {
    const size_t p = NextRunStart(d, i, end);
    if (p > i) literals(d + i, p - i);
    if (p == end) return;
    const size_t len = RunLength(d + p, std::min<size_t>(kMaxMatch, end - p), d[p - 1]);
    run(static_cast<int>(len));
    i = p + len;
  }
}

// Huffman code lengths for freq[0, n), none longer than `limit`; symbols of frequency 0 get 0.
// At least two symbols get a code, so the code is complete (every inflate accepts it).
void CodeLengths(const uint32_t* freq_in, int n, int limit, uint8_t* lengths) {
  std::array<uint32_t, kLitLenCodes> freq{};
  std::copy(freq_in, freq_in + n, freq.begin());
  int used = 0;
  for (int s = 0; s < n; ++s) used += freq[s] > 0;
  for (int s = 0; s < n && used < 2; ++s)
    if (freq[s] == 0) freq[s] = 1, ++used;
  // Leaves sorted by frequency, then the two-queue Huffman construction.
  std::array<int, kLitLenCodes> order{};
  int m = 0;
  for (int s = 0; s < n; ++s)
    if (freq[s] > 0) order[m++] = s;
  std::stable_sort(order.begin(), order.begin() + m, [&](int a, int b) { return freq[a] < freq[b]; });
  // Nodes 0..m-1 are the leaves in that order, m.. the internal nodes in creation order.
  std::array<uint64_t, 2 * kLitLenCodes> weight{};
  std::array<int, 2 * kLitLenCodes> parent{};
  for (int i = 0; i < m; ++i) weight[i] = freq[order[i]];
  int leaf = 0, inner = m, next = m;
  auto take = [&] {
    if (leaf < m && (inner >= next || weight[leaf] <= weight[inner])) return leaf++;
    return inner++;
  };
  while (next < 2 * m - 1) {
    const int a = take(), b = take();
    weight[next] = weight[a] + weight[b];
    parent[a] = parent[b] = next;
    ++next;
  }
  // Depths from the root (the last node) down; internal nodes were made after their children.
  std::array<int, 2 * kLitLenCodes> depth{};
  depth[2 * m - 2] = 0;
  for (int i = 2 * m - 3; i >= 0; --i) depth[i] = depth[parent[i]] + 1;
  // Count codes per length, fold the too-long ones into `limit` and restore Kraft's equality.
  std::array<int, 64> count{};
  for (int i = 0; i < m; ++i) ++count[std::min(depth[i], limit)];
  uint64_t total = 0;
  for (int len = 1; len <= limit; ++len) total += uint64_t(count[len]) << (limit - len);
  while (total > (uint64_t(1) << limit)) {
    --count[limit];
    for (int len = limit - 1; len > 0; --len)
      if (count[len] > 0) {
        --count[len];
        count[len + 1] += 2;
        break;
      }
    --total;
  }
  // The least frequent symbols get the longest codes.
  std::fill(lengths, lengths + n, uint8_t(0));
  int i = 0;
  for (int len = limit; len >= 1; --len)
    for (int k = 0; k < count[len]; ++k) lengths[order[i++]] = static_cast<uint8_t>(len);
}

// Canonical codes (RFC 1951 3.2.2), bit-reversed for LSB-first output.
void CanonicalCodes(const uint8_t* lengths, int n, uint16_t* codes) {
  int count[16] = {0};
  for (int s = 0; s < n; ++s) ++count[lengths[s]];
  count[0] = 0;
  int next[16] = {0};
  int code = 0;
  for (int len = 1; len < 16; ++len) next[len] = code = (code + count[len - 1]) << 1;
  for (int s = 0; s < n; ++s) {
    const int len = lengths[s];
    if (len == 0) continue;
    int c = next[len]++, r = 0;
    for (int b = 0; b < len; ++b) r = (r << 1) | ((c >> b) & 1);
    codes[s] = static_cast<uint16_t>(r);
  }
}

// LSB-first bits. Each Put stores 8 bytes and advances by the whole bytes filled: no branch, and
// the output needs 8 bytes of slack past its end.
static_assert(std::endian::native == std::endian::little, "BitWriter stores words little-endian");
class BitWriter {
 public:
  explicit BitWriter(unsigned char* out) : out_(out) {}
  void Put(uint64_t bits, int count) {  // count <= 32
    buf_ |= bits << fill_;
    fill_ += count;
    Flush();
  }
  // Literals p[0, n), table[s] = code | length << 16 (length <= 15): three codes per store, so
  // the chain per code is an add, a shift and an or.
  void PutLiterals(const unsigned char* p, size_t n, const uint32_t* table) {
    size_t k = 0;
    for (; k + 3 <= n; k += 3) {
      const uint32_t e0 = table[p[k]], e1 = table[p[k + 1]], e2 = table[p[k + 2]];
      buf_ |= uint64_t(e0 & 0xffff) << fill_;
      fill_ += e0 >> 16;
      buf_ |= uint64_t(e1 & 0xffff) << fill_;
      fill_ += e1 >> 16;
      buf_ |= uint64_t(e2 & 0xffff) << fill_;
      fill_ += e2 >> 16;
      Flush();
    }
    for (; k < n; ++k) Put(table[p[k]] & 0xffff, static_cast<int>(table[p[k]] >> 16));
  }
  // Pads to a byte boundary (the bytes are already stored).
  void AlignToByte() {
    if (fill_ > 0) ++out_;
    buf_ = 0;
    fill_ = 0;
  }
  void Bytes(const unsigned char* p, size_t n) {  // after AlignToByte
    if (n > 0) std::memcpy(out_, p, n);
    out_ += n;
  }
  unsigned char* end() const { return out_; }

 private:
  // Stores the 8 bytes of the buffer and advances by the whole bytes filled (at most 7 bits stay).
  void Flush() {
    std::memcpy(out_, &buf_, 8);  // little-endian hosts (x86-64, AArch64)
    out_ += fill_ >> 3;
    buf_ >>= fill_ & ~7;
    fill_ &= 7;
  }
  unsigned char* out_;
  uint64_t buf_ = 0;
  int fill_ = 0;
};

// The code-length sequence (RFC 1951 3.2.7) as (symbol, extra) items, with symbol frequencies.
struct LengthItems {
  std::vector<std::pair<uint8_t, uint8_t>> items;
  std::array<uint32_t, kCodeLengthCodes> freq{};
  void Add(int symbol, int extra) {
    items.emplace_back(static_cast<uint8_t>(symbol), static_cast<uint8_t>(extra));
    ++freq[symbol];
  }
};
LengthItems RunLengthCode(const uint8_t* lengths, int n) {
  LengthItems r;
  for (int i = 0; i < n;) {
    const int cur = lengths[i];
    int run = 1;
    while (i + run < n && lengths[i + run] == cur) ++run;
    i += run;
    if (cur == 0) {
      for (; run >= 11; run -= std::min(run, 138)) r.Add(18, std::min(run, 138) - 11);
      if (run >= 3) r.Add(17, run - 3), run = 0;
      for (; run > 0; --run) r.Add(0, 0);
    } else {
      r.Add(cur, 0);
      --run;
      for (; run >= 3; run -= std::min(run, 6)) r.Add(16, std::min(run, 6) - 3);
      for (; run > 0; --run) r.Add(cur, 0);
    }
  }
  return r;
}

constexpr int kExtraBits[kCodeLengthCodes] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2, 3, 7};
constexpr int kCodeLengthOrder[kCodeLengthCodes] = {16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15};

void StoredBlocks(const unsigned char* d, size_t begin, size_t end, bool final, BitWriter& w) {
  do {
    const size_t n = std::min<size_t>(65535, end - begin);
    const bool last = final && begin + n == end;
    w.Put(last ? 1 : 0, 1);
    w.Put(0, 2);
    w.AlignToByte();
    const unsigned char len[4] = {static_cast<unsigned char>(n), static_cast<unsigned char>(n >> 8),
                                  static_cast<unsigned char>(~n), static_cast<unsigned char>((~n) >> 8)};
    w.Bytes(len, 4);
    w.Bytes(d + begin, n);
    begin += n;
  } while (begin < end);
}

size_t StoredBits(size_t n) { return 8 * (n + 5 * (n / 65535 + 1)) + 8; }

void Block(const unsigned char* d, size_t begin, size_t end, bool final, BitWriter& w) {
  const LengthTable& lt = Lengths();
  std::array<uint32_t, kLitLenCodes> freq{};
  uint64_t extra_bits = 0, matches = 0;
  // The block is cut into tokens twice, to count them and then to write them, instead of storing a
  // token per byte in between (cutting is a 4-byte compare per byte).
  // Literals into four histograms in turn, so that repeated bytes do not wait on one counter.
  uint32_t lit_freq[4][256] = {};
  Tokenize(
      d, begin, end,
      [&](const unsigned char* p, size_t n) {
        size_t k = 0;
        for (; k + 4 <= n; k += 4) ++lit_freq[0][p[k]], ++lit_freq[1][p[k + 1]], ++lit_freq[2][p[k + 2]], ++lit_freq[3][p[k + 3]];
        for (; k < n; ++k) ++lit_freq[0][p[k]];
      },
      [&](int len) {
        ++freq[lt.of[len].symbol];
        extra_bits += lt.of[len].extra_bits;
        ++matches;
      });
  for (int s = 0; s < 256; ++s) freq[s] = lit_freq[0][s] + lit_freq[1][s] + lit_freq[2][s] + lit_freq[3][s];
  freq[256] = 1;  // end of block
  uint8_t lengths[kLitLenCodes + 2];
  CodeLengths(freq.data(), kLitLenCodes, 15, lengths);
  int hlit = kLitLenCodes;
  while (hlit > 257 && lengths[hlit - 1] == 0) --hlit;
  lengths[hlit] = lengths[hlit + 1] = 1;  // two distance codes of one bit; only distance 1 is used
  const LengthItems items = RunLengthCode(lengths, hlit + 2);
  uint8_t cl_lengths[kCodeLengthCodes];
  CodeLengths(items.freq.data(), kCodeLengthCodes, 7, cl_lengths);
  int hclen = kCodeLengthCodes;
  while (hclen > 4 && cl_lengths[kCodeLengthOrder[hclen - 1]] == 0) --hclen;

  uint64_t bits = 3 + 5 + 5 + 4 + 3 * hclen + extra_bits + matches;  // matches: their distance bit
  for (const auto& [s, e] : items.items) bits += cl_lengths[s] + kExtraBits[s];
  for (int s = 0; s < kLitLenCodes; ++s) bits += uint64_t(freq[s]) * lengths[s];
  if (bits >= StoredBits(end - begin)) return StoredBlocks(d, begin, end, final, w);

  uint16_t codes[kLitLenCodes] = {0}, cl_codes[kCodeLengthCodes] = {0};
  CanonicalCodes(lengths, hlit, codes);
  CanonicalCodes(cl_lengths, kCodeLengthCodes, cl_codes);
  w.Put(final ? 1 : 0, 1);
  w.Put(2, 2);  // dynamic Huffman
  w.Put(hlit - 257, 5);
  w.Put(1, 5);  // HDIST: two distance codes
  w.Put(hclen - 4, 4);
  for (int i = 0; i < hclen; ++i) w.Put(cl_lengths[kCodeLengthOrder[i]], 3);
  for (const auto& [s, e] : items.items) {
    w.Put(cl_codes[s], cl_lengths[s]);
    if (kExtraBits[s]) w.Put(e, kExtraBits[s]);
  }
  uint32_t literal_codes[256];
  for (int s = 0; s < 256; ++s) literal_codes[s] = codes[s] | uint32_t(lengths[s]) << 16;
  // Distance 1 is code 0 of the distance alphabet: the single bit 0.
  Tokenize(
      d, begin, end, [&](const unsigned char* p, size_t n) { w.PutLiterals(p, n, literal_codes); },
      [&](int len) {
        const LengthCode& c = lt.of[len];
        w.Put(codes[c.symbol] | (uint64_t(c.extra) << lengths[c.symbol]), lengths[c.symbol] + c.extra_bits + 1);
      });
  w.Put(codes[256], lengths[256]);
}

}  // namespace

void AppendZlibStream(const unsigned char* data, size_t size, std::vector<unsigned char>* out) {
  const size_t blocks = size / kBlockBytes + 1;
  const size_t start = out->size();
  // Every block costs at most its stored form; the header, trailer and bit padding come on top.
  out->resize(start + 2 + size + 5 * (size / 65535 + 1) + 16 * blocks + 64);  // 8 of slack included
  unsigned char* p = out->data() + start;
  p[0] = 0x78;  // deflate, 32 KiB window
  p[1] = 0x01;  // no dictionary, fastest-level hint; (0x78 * 256 + 0x01) % 31 == 0
  BitWriter w(p + 2);
  if (size == 0) {
    StoredBlocks(data, 0, 0, true, w);
  } else {
    for (size_t b = 0; b < size; b += kBlockBytes) Block(data, b, std::min(size, b + kBlockBytes), b + kBlockBytes >= size, w);
  }
  w.AlignToByte();
  unsigned char* e = w.end();
  const uint32_t adler = libdeflate_adler32(1, data, size);
  for (int b = 3; b >= 0; --b) *e++ = static_cast<unsigned char>(adler >> (8 * b));
  out->resize(static_cast<size_t>(e - out->data()));
}

}  // namespace fa
