#include "flowanything/io/image_codec.h"

#include <spng.h>
#include <turbojpeg.h>
#include <libdeflate.h>

#include <cstdlib>
#include <cstring>
#include <memory>

#include <opencv2/imgproc.hpp>

#include "flowanything/io/deflate.h"
#include "flowanything/io/image_io.h"
#include "flowanything/io/pnm.h"
#include "flowanything/util/error.h"
#include "flowanything/util/plugin.h"

namespace fa {
namespace {

uint32_t Be32(const unsigned char* p) { return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3]; }

bool IsPng(const unsigned char* d, size_t n) { return n >= 8 && std::memcmp(d, "\x89PNG\r\n\x1a\n", 8) == 0; }
bool IsJpeg(const unsigned char* d, size_t n) { return n >= 3 && d[0] == 0xFF && d[1] == 0xD8 && d[2] == 0xFF; }

// PNG: IHDR, then whether a tRNS chunk comes before the image data.
bool PeekPng(const unsigned char* d, size_t n, ImageHeader* h) {
  if (n < 33 || std::memcmp(d + 12, "IHDR", 4) != 0) return false;
  h->width = static_cast<int>(std::min<uint32_t>(Be32(d + 16), 1u << 30));
  h->height = static_cast<int>(std::min<uint32_t>(Be32(d + 20), 1u << 30));
  const int bits = d[24], type = d[25];
  bool trns = false;
  for (size_t off = 8; off + 12 <= n;) {
    const uint32_t len = Be32(d + off);
    if (std::memcmp(d + off + 4, "IDAT", 4) == 0) break;
    if (std::memcmp(d + off + 4, "tRNS", 4) == 0) trns = true;
    if (len > n) break;
    off += 12 + static_cast<size_t>(len);
  }
  h->depth = bits == 16 ? CV_16U : CV_8U;
  switch (type) {
    case 0: h->channels = 1; break;                 // grey (OpenCV ignores a grey tRNS)
    case 2: case 3: h->channels = trns ? 4 : 3; break;
    case 4: case 6: h->channels = 4; break;
    default: return false;
  }
  return h->width > 0 && h->height > 0;
}

struct SpngCtx {
  spng_ctx* ctx;
  explicit SpngCtx(int flags) : ctx(spng_ctx_new(flags)) {}
  ~SpngCtx() { spng_ctx_free(ctx); }
};

// One row of a BGR(A) or grey image in PNG's sample order: RGB(A), 16-bit samples big-endian. The
// reordering is its own inverse, so it also turns a decoded PNG row back into OpenCV's order.
void PngRow(const unsigned char* src, int cols, int ch, bool wide, unsigned char* dst) {
  if (!wide && ch == 1) {
    std::memcpy(dst, src, cols);
  } else if (!wide && ch == 3) {
    for (int x = 0; x < cols; ++x, src += 3, dst += 3) dst[0] = src[2], dst[1] = src[1], dst[2] = src[0];
  } else if (!wide) {
    for (int x = 0; x < cols; ++x, src += 4, dst += 4) dst[0] = src[2], dst[1] = src[1], dst[2] = src[0], dst[3] = src[3];
  } else {
    for (int x = 0; x < cols; ++x, src += 2 * ch, dst += 2 * ch)
      for (int c = 0; c < ch; ++c) {
        const int from = (ch >= 3 && c < 3) ? 2 - c : c;
        uint16_t v;
        std::memcpy(&v, src + 2 * from, 2);
        dst[2 * c] = static_cast<unsigned char>(v >> 8), dst[2 * c + 1] = static_cast<unsigned char>(v);
      }
  }
}

// Undoes PNG filter `type` on one row of n bytes in place (RFC 2083 6), `prior` the row above
// (unfiltered; zeros for the first row), bpp bytes per pixel. False for an unknown filter type.
bool Unfilter(int type, unsigned char* row, const unsigned char* prior, size_t n, int bpp) {
  switch (type) {
    case 0: return true;
    case 1:
      for (size_t i = bpp; i < n; ++i) row[i] = static_cast<unsigned char>(row[i] + row[i - bpp]);
      return true;
    case 2:
      for (size_t i = 0; i < n; ++i) row[i] = static_cast<unsigned char>(row[i] + prior[i]);
      return true;
    case 3:
      for (size_t i = 0; i < n; ++i) {
        const int left = i >= size_t(bpp) ? row[i - bpp] : 0;
        row[i] = static_cast<unsigned char>(row[i] + ((left + prior[i]) >> 1));
      }
      return true;
    case 4:
      for (size_t i = 0; i < n; ++i) {
        const int a = i >= size_t(bpp) ? row[i - bpp] : 0, b = prior[i], c = i >= size_t(bpp) ? prior[i - bpp] : 0;
        const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        row[i] = static_cast<unsigned char>(row[i] + (pa <= pb && pa <= pc ? a : pb <= pc ? b : c));
      }
      return true;
    default: return false;
  }
}

// The common PNG (8-bit grey, RGB or RGBA, not interlaced, no palette or tRNS, every CRC right,
// one zlib stream filling the IDAT chunks exactly) through libdeflate, 2-3x faster than libspng
// with zlib. False for anything else, which libspng then decodes (or reports).
bool DecodeCommonPng(const std::vector<unsigned char>& bytes, cv::Mat* out) {
  const unsigned char* d = bytes.data();
  const size_t n = bytes.size();
  // 8-bit, a 13-byte IHDR, deflate, filter method 0, not interlaced (libspng rejects other methods).
  if (n < 33 || Be32(d + 8) != 13 || d[24] != 8 || d[26] != 0 || d[27] != 0 || d[28] != 0) return false;
  const int type = d[25];
  const int ch = type == 0 ? 1 : type == 2 ? 3 : type == 6 ? 4 : 0;
  const uint32_t w = Be32(d + 16), h = Be32(d + 20);
  if (ch == 0 || w == 0 || h == 0 || w > uint32_t(kMaxImageSide) || h > uint32_t(kMaxImageSide)) return false;
  // Walk the chunks: critical ones must be IHDR, IDAT (consecutive), IEND with correct CRCs;
  // ancillary ones are skipped as libspng skips them (tRNS changes the channels: not here).
  std::vector<std::pair<const unsigned char*, size_t>> idat;  // the IDAT chunks' data, in order
  bool idat_done = false, end = false;
  for (size_t off = 8; off + 12 <= n && !end;) {
    const uint32_t len = Be32(d + off);
    if (len > n - off - 12 || len > 0x7fffffffu) return false;
    const unsigned char* t = d + off + 4;
    for (int k = 0; k < 4; ++k)  // letters, the reserved bit clear: anything else goes to libspng
      if (!((t[k] >= 'A' && t[k] <= 'Z') || (t[k] >= 'a' && t[k] <= 'z')) || (k == 2 && (t[k] & 0x20))) return false;
    const bool critical = (t[0] & 0x20) == 0;
    if (std::memcmp(t, "tRNS", 4) == 0 || std::memcmp(t, "PLTE", 4) == 0) return false;
    if (critical && libdeflate_crc32(0, t, len + 4) != Be32(t + 4 + len)) return false;
    if (std::memcmp(t, "IDAT", 4) == 0) {
      if (idat_done) return false;
      idat.emplace_back(t + 4, len);
    } else {
      if (!idat.empty()) idat_done = true;
      if (std::memcmp(t, "IEND", 4) == 0) end = true;
      else if (critical && std::memcmp(t, "IHDR", 4) != 0) return false;  // an unknown critical chunk
      if (std::memcmp(t, "IHDR", 4) == 0 && off != 8) return false;
    }
    off += 12 + static_cast<size_t>(len);
  }
  if (!end || idat.empty()) return false;
  const size_t row_bytes = size_t(w) * ch, line = row_bytes + 1;
  // One zlib stream: the chunk's data in place, or the chunks joined.
  std::vector<unsigned char> joined;
  const unsigned char* stream = idat[0].first;
  size_t stream_size = idat[0].second;
  if (idat.size() > 1) {
    for (const auto& [p, len] : idat) joined.insert(joined.end(), p, p + len);
    stream = joined.data(), stream_size = joined.size();
  }
  const std::unique_ptr<unsigned char[]> raw(new unsigned char[line * h]);  // every byte is written
  struct Decompressor {
    libdeflate_decompressor* p = libdeflate_alloc_decompressor();
    ~Decompressor() { libdeflate_free_decompressor(p); }
  } dec;
  size_t used = 0, got = 0;
  if (!dec.p || libdeflate_zlib_decompress_ex(dec.p, stream, stream_size, raw.get(), line * h, &used, &got) !=
                    LIBDEFLATE_SUCCESS ||
      used != stream_size || got != line * h)
    return false;
  cv::Mat m(static_cast<int>(h), static_cast<int>(w), CV_8UC(ch));
  const std::vector<unsigned char> zeros(row_bytes, 0);
  for (uint32_t y = 0; y < h; ++y) {
    unsigned char* r = raw.get() + line * y + 1;
    const unsigned char* prior = y == 0 ? zeros.data() : r - line;
    if (!Unfilter(r[-1], r, prior, row_bytes, ch)) return false;
    PngRow(r, static_cast<int>(w), ch, false, m.ptr<unsigned char>(static_cast<int>(y)));
  }
  *out = m;
  return true;
}

cv::Mat DecodePng(const std::vector<unsigned char>& bytes, const std::string& what) {
  ImageHeader h;
  if (!PeekPng(bytes.data(), bytes.size(), &h)) throw FileError(what, "not a readable image (corrupt PNG header)");
  cv::Mat fast;
  if (DecodeCommonPng(bytes, &fast)) return fast;
  SpngCtx c(0);
  if (!c.ctx) throw Error("out of memory");
  spng_set_image_limits(c.ctx, kMaxImageSide, kMaxImageSide);
  spng_set_chunk_limits(c.ctx, size_t(1) << 28, size_t(1) << 28);
  spng_set_png_buffer(c.ctx, bytes.data(), bytes.size());
  spng_ihdr ihdr{};
  int err = spng_get_ihdr(c.ctx, &ihdr);
  if (err) throw FileError(what, std::string("cannot decode PNG (") + spng_strerror(err) + ")");
  int fmt = 0;
  const bool sixteen = ihdr.bit_depth == 16;
  switch (h.channels) {
    case 1: fmt = sixteen ? SPNG_FMT_PNG : SPNG_FMT_G8; break;
    case 3: fmt = sixteen ? SPNG_FMT_PNG : SPNG_FMT_RGB8; break;
    default: fmt = sixteen ? SPNG_FMT_RGBA16 : SPNG_FMT_RGBA8; break;
  }
  if (sixteen && (ihdr.color_type == SPNG_COLOR_TYPE_INDEXED)) fmt = h.channels == 3 ? SPNG_FMT_RGB8 : SPNG_FMT_RGBA8;
  const int depth = (fmt == SPNG_FMT_RGB8 || fmt == SPNG_FMT_RGBA8 || fmt == SPNG_FMT_G8) ? CV_8U : CV_16U;
  cv::Mat m(static_cast<int>(ihdr.height), static_cast<int>(ihdr.width), CV_MAKETYPE(depth, h.channels));
  size_t len = 0;
  err = spng_decoded_image_size(c.ctx, fmt, &len);
  if (err || len != m.total() * m.elemSize())
    throw FileError(what, std::string("cannot decode PNG (") + (err ? spng_strerror(err) : "unexpected layout") + ")");
  err = spng_decode_image(c.ctx, m.data, len, fmt, h.channels == 4 ? SPNG_DECODE_TRNS : 0);
  if (err) throw FileError(what, std::string("cannot decode PNG (") + spng_strerror(err) + ")");
  if (h.channels == 3) cv::cvtColor(m, m, cv::COLOR_RGB2BGR);
  if (h.channels == 4) cv::cvtColor(m, m, cv::COLOR_RGBA2BGRA);
  return m;
}

struct TjHandle {
  tjhandle h;
  explicit TjHandle(bool compress) : h(compress ? tjInitCompress() : tjInitDecompress()) {}
  ~TjHandle() {
    if (h) tjDestroy(h);
  }
};

// Empty when libjpeg-turbo cannot do it here (e.g. CMYK): the plugin then tries.
cv::Mat DecodeJpeg(const std::vector<unsigned char>& bytes, const std::string& what) {
  TjHandle t(false);
  int w = 0, h = 0, sub = 0, cs = 0;
  if (!t.h || tjDecompressHeader3(t.h, bytes.data(), bytes.size(), &w, &h, &sub, &cs) != 0) return {};
  if (cs == TJCS_CMYK || cs == TJCS_YCCK) return {};
  if (w > kMaxImageSide || h > kMaxImageSide) throw FileError(what, "image too large (" + std::to_string(w) + "x" + std::to_string(h) + ")");
  const bool grey = cs == TJCS_GRAY;
  cv::Mat m(h, w, grey ? CV_8UC1 : CV_8UC3);
  if (tjDecompress2(t.h, bytes.data(), bytes.size(), m.data, w, static_cast<int>(m.step), h, grey ? TJPF_GRAY : TJPF_BGR, 0) != 0) {
    // Warnings (e.g. extraneous bytes) still give the image; errors do not.
    if (tjGetErrorCode(t.h) == TJERR_FATAL) throw FileError(what, std::string("cannot decode JPEG (") + tjGetErrorStr2(t.h) + ")");
  }
  return m;
}

}  // namespace

const CvCodecsPluginApi* CvCodecsPlugin(std::string* why) {
  return OpenPluginTable<CvCodecsPluginApi>(kCvCodecsPluginFile, "fa_cvcodecs_plugin_api", kCvCodecsPluginVersion, why);
}

namespace {
const CvCodecsPluginApi* CvCodecs(std::string* why) { return CvCodecsPlugin(why); }
}  // namespace

bool PeekImageHeader(const unsigned char* data, size_t size, ImageHeader* header) {
  *header = ImageHeader();
  if (IsPng(data, size)) return PeekPng(data, size, header);
  if (IsJpeg(data, size)) {
    TjHandle t(false);
    int w = 0, h = 0, sub = 0, cs = 0;
    if (!t.h || tjDecompressHeader3(t.h, data, size, &w, &h, &sub, &cs) != 0) return false;
    header->width = w;
    header->height = h;
    header->channels = cs == TJCS_GRAY ? 1 : 3;
    header->depth = CV_8U;
    return true;
  }
  return false;
}

cv::Mat DecodeImage(const std::vector<unsigned char>& bytes, const std::string& what) {
  if (IsPng(bytes.data(), bytes.size())) return DecodePng(bytes, what);
  if (IsJpeg(bytes.data(), bytes.size())) {
    cv::Mat m = DecodeJpeg(bytes, what);
    if (!m.empty()) return m;
  }
  if (IsPnm(bytes)) {  // binary PPM / PGM without the plugin; P6 is RGB on disk
    cv::Mat m = DecodePnm(bytes, what);
    if (m.channels() == 3) cv::cvtColor(m, m, cv::COLOR_RGB2BGR);
    return m;
  }
  std::string why;
  const CvCodecsPluginApi* api = CvCodecs(&why);
  if (!api) throw FileError(what, "not a PNG or JPEG, and other image formats need OpenCV's codecs: " + why);
  cv::Mat m;
  std::string error;
  if (!api->decode(bytes, &m, &error))
    throw FileError(what, error.empty() ? "not a readable image (unknown format or corrupt data)"
                                        : "cannot decode image (" + FirstLine(error) + ")");
  return m;
}


std::vector<unsigned char> EncodePngBytes(const cv::Mat& image, PngContent content) {
  const int ch = image.channels();
  if (image.empty() || (image.depth() != CV_8U && image.depth() != CV_16U) || (ch != 1 && ch != 3 && ch != 4))
    throw Error("PNG encoding: unsupported image (" + std::to_string(image.cols) + "x" + std::to_string(image.rows) + ", type " +
                std::to_string(image.type()) + ")");
  const bool wide = image.depth() == CV_16U;
  const size_t row_bytes = size_t(image.cols) * image.elemSize();
  const size_t line = 1 + row_bytes;  // filter type, then the row
  // The scanlines in PNG order (RGB(A), big-endian samples), Up-filtered for photos: each byte
  // minus the one above it (row 0 unfiltered).
  std::vector<unsigned char> lines(line * image.rows);
  std::vector<unsigned char> rows[2] = {std::vector<unsigned char>(row_bytes), std::vector<unsigned char>(row_bytes)};
  const bool up = content == PngContent::kPhoto;
  for (int y = 0; y < image.rows; ++y) {
    unsigned char* raw = rows[y & 1].data();
    PngRow(image.ptr<unsigned char>(y), image.cols, ch, wide, raw);
    unsigned char* out = lines.data() + line * y;
    const unsigned char* above = rows[(y + 1) & 1].data();
    if (up && y > 0) {
      out[0] = 2;
      for (size_t i = 0; i < row_bytes; ++i) out[1 + i] = static_cast<unsigned char>(raw[i] - above[i]);
    } else {
      out[0] = 0;
      std::memcpy(out + 1, raw, row_bytes);
    }
  }
  std::vector<unsigned char> stream;
  AppendZlibStream(lines.data(), lines.size(), &stream);
  std::vector<unsigned char>().swap(lines);
  static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  std::vector<unsigned char> png(kSignature, kSignature + 8);
  png.reserve(stream.size() + 1024);
  auto put32 = [&](uint32_t v) {
    for (int b = 3; b >= 0; --b) png.push_back(static_cast<unsigned char>(v >> (8 * b)));
  };
  // A chunk: length, type and data, then the CRC of type and data.
  auto chunk = [&](const char* type, auto&& write_data) {
    const size_t at = png.size();
    put32(0);
    for (int k = 0; k < 4; ++k) png.push_back(static_cast<unsigned char>(type[k]));
    write_data();
    const size_t len = png.size() - at - 8;
    for (int b = 3; b >= 0; --b) png[at + 3 - b] = static_cast<unsigned char>(len >> (8 * b));
    put32(libdeflate_crc32(0, png.data() + at + 4, len + 4));
  };
  chunk("IHDR", [&] {
    put32(static_cast<uint32_t>(image.cols));
    put32(static_cast<uint32_t>(image.rows));
    png.push_back(wide ? 16 : 8);
    png.push_back(ch == 1 ? 0 : ch == 3 ? 2 : 6);  // grey, RGB, RGBA
    png.push_back(0), png.push_back(0), png.push_back(0);  // deflate, adaptive filters, no interlace
  });
  constexpr size_t kMaxChunk = size_t(1) << 30;  // a chunk holds < 2^31 bytes
  for (size_t at = 0; at < stream.size(); at += kMaxChunk)
    chunk("IDAT", [&] { png.insert(png.end(), stream.begin() + at, stream.begin() + std::min(stream.size(), at + kMaxChunk)); });
  chunk("IEND", [] {});
  return png;
}

std::vector<unsigned char> EncodeJpegBytes(const cv::Mat& image, int quality) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
    throw Error("JPEG encoding: expected an 8-bit grey or BGR image");
  const cv::Mat m = image.isContinuous() ? image : image.clone();
  TjHandle t(true);
  unsigned char* buf = nullptr;
  unsigned long len = 0;
  const bool grey = m.channels() == 1;
  if (!t.h || tjCompress2(t.h, m.data, m.cols, static_cast<int>(m.step), m.rows, grey ? TJPF_GRAY : TJPF_BGR, &buf, &len,
                          grey ? TJSAMP_GRAY : TJSAMP_420, std::clamp(quality, 1, 100), 0) != 0) {
    if (buf) tjFree(buf);
    throw Error("JPEG encoding failed");
  }
  std::vector<unsigned char> out(buf, buf + len);
  tjFree(buf);
  return out;
}

std::vector<unsigned char> EncodeWithPlugin(const cv::Mat& image, const std::string& ext) {
  std::string why;
  const CvCodecsPluginApi* api = CvCodecs(&why);
  if (!api) throw Error("writing " + ext + " files needs OpenCV's codecs: " + why);
  std::vector<unsigned char> out;
  std::string error;
  if (!api->encode(ext, image, &out, &error)) throw Error("encoding " + ext + " failed (" + FirstLine(error) + ")");
  return out;
}

}  // namespace fa
