#include "flowanything/report/report_util.h"

#include <cmath>
#include <cstdio>

#include "flowanything/io/file.h"

namespace fa {

std::string HtmlEscape(const std::string& s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string FormatFixed(double v, int decimals) {
  if (std::isnan(v)) return "-";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

const char* const kReportBaseStyle = R"(
body{font-family:system-ui,sans-serif;margin:24px;color:#222;background:#fafafa;max-width:1400px}
h1{margin-bottom:4px}h2{border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:32px}
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right;font-size:13px}
th{background:#eee}td:first-child,th:first-child{text-align:left}
.path{color:#666;font-family:monospace}.charts{display:flex;flex-wrap:wrap;gap:16px}
svg{background:#fff;border:1px solid #ddd}.ct{font-size:13px;font-weight:600}.cl{font-size:10px;fill:#444}
.bad{color:#b00;font-weight:600}.note{color:#555;font-size:13px}
)";

void WriteFilesAtomically(const std::vector<std::pair<std::string, std::string>>& files) {
  std::vector<AtomicFile> temps;  // an error on the way removes the temporaries not yet renamed
  temps.reserve(files.size());
  for (const auto& [path, bytes] : files) temps.emplace_back(path).Write(bytes);
  for (AtomicFile& t : temps) t.Commit();
}

}  // namespace fa
