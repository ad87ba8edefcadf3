#pragma once
// A fast zlib-stream (RFC 1950/1951) encoder for PNG image data: run-length matches (distance 1,
// zlib's Z_RLE strategy) and one dynamic Huffman table per block. On filtered image rows it is
// 4-6x faster than zlib's fastest settings at about the same size (docs/performance.md). Any
// inflate decodes it; a block that would not shrink is stored.
#include <cstddef>
#include <vector>

namespace fa {

// Appends the zlib stream of data[0, size) to *out: header, deflate blocks, Adler-32.
void AppendZlibStream(const unsigned char* data, size_t size, std::vector<unsigned char>* out);

}  // namespace fa
