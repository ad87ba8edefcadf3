#pragma once
// Helpers the HTML reports share (`inspect`'s dataset report, `plot`'s training curves): HTML
// escaping, number formatting, the base style sheet, and writing the outputs atomically.
#include <string>
#include <utility>
#include <vector>

namespace fa {

// `s` with & < > " replaced by their entities: safe inside element text and quoted attributes.
std::string HtmlEscape(const std::string& s);

// `v` with `decimals` digits after the point; "-" for NaN, "inf" / "-inf" for infinities.
std::string FormatFixed(double v, int decimals);

// The style sheet both reports start from (page, headings, tables, chart frames and their text
// classes .ct (title) and .cl (labels), .path, .charts, .note, .bad).
extern const char* const kReportBaseStyle;

// Writes every (path, bytes) file whole or not at all: each goes to its temporary NAME.partial
// (io/file.h's AtomicFile) first, and only when all are written are they renamed into place. On an error the
// temporary files are removed and fa::Error naming the file is thrown; files already in place
// before the call are untouched unless every write succeeded.
void WriteFilesAtomically(const std::vector<std::pair<std::string, std::string>>& files);

}  // namespace fa
