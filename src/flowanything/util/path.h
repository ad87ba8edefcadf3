#pragma once
// File names judged by extension, written once: the lower-cased extension, a test against a list,
// and the one list of photo extensions, so that every command accepts the same photos.
#include <initializer_list>
#include <string>
#include <string_view>

namespace fa {

// The extension of the file name with its dot, ASCII lower-cased ("dir/A.PNG" -> ".png"), by
// std::filesystem's rules: "" for "a" and for ".hidden", ".gz" for "a.tar.gz".
std::string LowerExtension(const std::string& path);

// True when LowerExtension(path) is one of `exts` (written lower-case, with the dot).
bool HasExtension(const std::string& path, std::initializer_list<std::string_view> exts);

// The photo extensions every input list accepts (generate's folders, flow's folders and frames,
// eval's masks): those OpenCV 4.6 decodes here (PNG and JPEG by our own codecs, the others
// through the imgcodecs plugin, io/image_codec.h): .png .jpg .jpeg .bmp .tif .tiff .webp .ppm .pgm.
bool IsImagePath(const std::string& path);

}  // namespace fa
