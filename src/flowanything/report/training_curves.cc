#include "flowanything/report/training_curves.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "flowanything/io/file.h"
#include "flowanything/io/image_io.h"
#include "flowanything/report/report_util.h"
#include "flowanything/train/run_files.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Drops the points at or after `step`: a resumed run redoes them.
void TruncateFrom(std::map<std::string, Series>& series, double step) {
  for (auto& [name, s] : series)
    while (!s.empty() && s.back().step >= step) s.pop_back();
}

// The record's finite fields, each appended to the series of its JSON name.
template <typename Record>
void AddFields(const Record& r, std::map<std::string, Series>& series) {
  for (const train::LogField<Record>& f : Record::Fields()) {
    const double v = r.*f.member;
    if (std::isfinite(v)) series[f.name].push_back({static_cast<double>(r.step), v});
  }
}

// ---- Axes ----

// Ticks at multiples of 1, 2 or 5 x 10^k inside [lo, hi], about `target` of them.
std::vector<double> NiceTicks(double lo, double hi, int target) {
  std::vector<double> ticks;
  if (!(std::isfinite(lo) && std::isfinite(hi) && hi > lo)) return ticks;
  const double raw = (hi - lo) / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double n = raw / mag;
  const double step = (n < 1.5 ? 1 : n < 3.5 ? 2 : n < 7.5 ? 5 : 10) * mag;
  for (double k = std::ceil(lo / step - 1e-9); k * step <= hi + step * 1e-9; k += 1) {
    const double v = k * step;
    ticks.push_back(std::abs(v) < step * 1e-9 ? 0.0 : v);
  }
  return ticks;
}

// Ticks for a log axis over [lo, hi] (values, both > 0): decades, with 2 and 5 when few.
std::vector<double> LogTicks(double lo, double hi) {
  std::vector<double> ticks;
  const double decades = std::log10(hi / lo);
  const std::vector<double> mults = decades <= 2.5 ? std::vector<double>{1, 2, 5} : std::vector<double>{1};
  const int every = std::max(1, static_cast<int>(std::ceil(decades / 7)));
  for (int e = static_cast<int>(std::floor(std::log10(lo))); e <= static_cast<int>(std::ceil(std::log10(hi))); ++e) {
    if (e % every != 0) continue;
    for (double m : mults) {
      const double v = m * std::pow(10.0, e);
      if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) ticks.push_back(v);
    }
  }
  if (ticks.size() < 2) ticks = NiceTicks(lo, hi, 4);
  return ticks;
}

struct Axis {
  double lo = 0, hi = 1;  // in axis units (log10 of the value on a log axis)
  bool log = false;
  std::vector<double> ticks;  // values
  bool empty = true;
  // 0 at lo, 1 at hi.
  double Frac(double v) const { return ((log ? std::log10(v) : v) - lo) / (hi - lo); }
};

Axis StepAxis(double first, double last) {
  Axis a;
  a.empty = false;
  a.lo = first;
  a.hi = last;
  if (!(a.hi > a.lo)) {
    a.lo = std::max(0.0, first - 1);
    a.hi = first + 1;
  }
  a.ticks = NiceTicks(a.lo, a.hi, 6);
  return a;
}

Axis ValueAxis(const Panel& p) {
  Axis a;
  a.log = p.log_y;
  double mn = std::numeric_limits<double>::infinity(), mx = -mn;
  for (const Curve& c : p.curves)
    for (const CurvePoint& q : c.points) {
      const double v = a.log ? std::log10(q.value) : q.value;
      mn = std::min(mn, v);
      mx = std::max(mx, v);
    }
  if (!(mn <= mx)) return a;
  a.empty = false;
  if (mx - mn < 1e-12 * std::max(1.0, std::abs(mx))) {
    const double pad = a.log ? 0.5 : (mx == 0 ? 1 : 0.1 * std::abs(mx));
    a.lo = mn - pad;
    a.hi = mx + pad;
  } else {
    const double pad = 0.05 * (mx - mn);
    a.lo = mn - pad;
    a.hi = mx + pad;
  }
  if (!a.log && mn >= 0) a.lo = std::max(a.lo, 0.0);
  a.ticks = a.log ? LogTicks(std::pow(10.0, a.lo), std::pow(10.0, a.hi)) : NiceTicks(a.lo, a.hi, 5);
  return a;
}

// Short tick text: 0, 0.25, 120, 20k, 1.5M, 1e-5.
std::string TickText(double v) {
  if (v == 0) return "0";
  char b[32];
  const double a = std::abs(v);
  if (a >= 1e4) {
    const char* suffix = a >= 1e9 ? "G" : a >= 1e6 ? "M" : "k";
    const double d = a >= 1e9 ? 1e9 : a >= 1e6 ? 1e6 : 1e3;
    std::snprintf(b, sizeof b, "%.3g%s", v / d, suffix);
    return b;
  }
  std::snprintf(b, sizeof b, "%.4g", v);
  std::string s = b;
  const size_t e = s.find('e');
  if (e != std::string::npos) {  // 1e-05 -> 1e-5
    std::string mant = s.substr(0, e), exp = s.substr(e + 1);
    const bool neg = !exp.empty() && exp[0] == '-';
    if (!exp.empty() && (exp[0] == '-' || exp[0] == '+')) exp.erase(0, 1);
    exp.erase(0, std::min(exp.find_first_not_of('0'), exp.size() - 1));
    s = mant + "e" + (neg ? "-" : "") + exp;
  }
  return s;
}

// ---- Layout, shared by the PNG and the SVGs ----

constexpr int kTitleBar = 36;
constexpr int kLeft = 64, kRight = 14, kTop = 28, kBottom = 40;

struct PanelGeometry {
  int w, h;
  cv::Rect plot;  // inside the panel
};

PanelGeometry Geometry(const CurvesOptions& o) {
  const int w = std::max(200, o.panel_width), h = std::max(150, o.panel_height);
  return {w, h, cv::Rect(kLeft, kTop, w - kLeft - kRight, h - kTop - kBottom)};
}

// Pixel position of a point within the plot rectangle (origin at its top-left).
cv::Point2d ToPlot(const CurvePoint& q, const Axis& x, const Axis& y, const cv::Rect& plot) {
  return {x.Frac(q.step) * (plot.width - 1), (1 - y.Frac(q.value)) * (plot.height - 1)};
}

// Where the legend of `size` goes (panel coordinates): the corner of the plot area its curves cross
// least (top right, top left, bottom right, bottom left, first on ties).
cv::Rect LegendBox(const Panel& p, const Axis& x, const Axis& y, const cv::Rect& plot, cv::Size size) {
  const int m = 6;
  const cv::Rect corners[4] = {{plot.x + plot.width - size.width - m, plot.y + m, size.width, size.height},
                               {plot.x + m, plot.y + m, size.width, size.height},
                               {plot.x + plot.width - size.width - m, plot.y + plot.height - size.height - m, size.width, size.height},
                               {plot.x + m, plot.y + plot.height - size.height - m, size.width, size.height}};
  int count[4] = {0, 0, 0, 0};
  for (const Curve& c : p.curves) {
    cv::Point2d prev;
    for (size_t i = 0; i < c.points.size(); ++i) {
      const cv::Point2d q = ToPlot(c.points[i], x, y, plot) + cv::Point2d(plot.x, plot.y);
      // Along the segment from the previous point, every 4 px or so.
      const int steps = i ? std::clamp(static_cast<int>(cv::norm(q - prev) / 4), 1, 200) : 1;
      for (int k = 1; k <= steps; ++k) {
        const cv::Point2d s = i ? prev + (q - prev) * (static_cast<double>(k) / steps) : q;
        for (int j = 0; j < 4; ++j) count[j] += corners[j].contains(cv::Point(static_cast<int>(s.x), static_cast<int>(s.y)));
      }
      prev = q;
    }
  }
  return corners[std::min_element(count, count + 4) - count];
}

// OpenCV's Hershey fonts draw ASCII only.
std::string Ascii(const std::string& s) {
  std::string o;
  for (unsigned char c : s) o += c >= 32 && c < 127 ? static_cast<char>(c) : '?';
  return o;
}

cv::Scalar Bgr(const Rgb& c) { return cv::Scalar(c.b, c.g, c.r); }

std::string Hex(const Rgb& c) {
  char b[8];
  std::snprintf(b, sizeof b, "#%02x%02x%02x", c.r, c.g, c.b);
  return b;
}

Series Visible(const Series& s, bool log_y, size_t max_points) {
  Series v;
  v.reserve(s.size());
  for (const CurvePoint& q : s)
    if (std::isfinite(q.value) && (!log_y || q.value > 0)) v.push_back(q);
  return Decimate(v, max_points);
}

Series Scaled(const Series& s, double k) {
  Series o = s;
  for (CurvePoint& q : o) q.value *= k;
  return o;
}

void DrawPanel(cv::Mat3b& img, const cv::Rect& where, const Panel& p, const Axis& x, const PanelGeometry& g) {
  cv::Mat3b panel = img(where);
  const Axis y = ValueAxis(p);
  const cv::Rect& r = g.plot;
  const cv::Scalar text(40, 40, 40), grid(232, 232, 232), frame(150, 150, 150);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  cv::putText(panel, Ascii(p.title), {r.x, 18}, font, 0.5, text, 1, cv::LINE_AA);
  cv::rectangle(panel, r, frame, 1);
  if (y.empty) {
    cv::putText(panel, "no values to draw", {r.x + r.width / 2 - 70, r.y + r.height / 2}, font, 0.45, frame, 1, cv::LINE_AA);
    return;
  }
  // Grid and ticks.
  for (double t : x.ticks) {
    const int px = r.x + static_cast<int>(std::lround(x.Frac(t) * (r.width - 1)));
    cv::line(panel, {px, r.y + 1}, {px, r.y + r.height - 2}, grid, 1);
    cv::line(panel, {px, r.y + r.height}, {px, r.y + r.height + 4}, frame, 1);
    const std::string s = TickText(t);
    const cv::Size sz = cv::getTextSize(s, font, 0.4, 1, nullptr);
    cv::putText(panel, s, {px - sz.width / 2, r.y + r.height + 18}, font, 0.4, text, 1, cv::LINE_AA);
  }
  cv::putText(panel, "step", {r.x + r.width / 2 - 14, g.h - 6}, font, 0.4, text, 1, cv::LINE_AA);
  for (double t : y.ticks) {
    const int py = r.y + static_cast<int>(std::lround((1 - y.Frac(t)) * (r.height - 1)));
    cv::line(panel, {r.x + 1, py}, {r.x + r.width - 2, py}, grid, 1);
    cv::line(panel, {r.x - 4, py}, {r.x, py}, frame, 1);
    const std::string s = TickText(t);
    const cv::Size sz = cv::getTextSize(s, font, 0.4, 1, nullptr);
    cv::putText(panel, s, {r.x - 7 - sz.width, py + sz.height / 2}, font, 0.4, text, 1, cv::LINE_AA);
  }
  // Curves, clipped to the plot area (drawn into its view), at 1/16 px.
  cv::Mat3b area = panel(r);
  constexpr int kShift = 4;
  auto fixed = [](const cv::Point2d& q) {
    return cv::Point(static_cast<int>(std::lround(q.x * (1 << kShift))), static_cast<int>(std::lround(q.y * (1 << kShift))));
  };
  for (const Curve& c : p.curves) {
    std::vector<cv::Point> pts;
    for (const CurvePoint& q : c.points) pts.push_back(fixed(ToPlot(q, x, y, r)));
    if (pts.size() > 1)
      cv::polylines(area, pts, false, Bgr(c.colour), c.thickness, cv::LINE_AA, kShift);
    if (c.markers || pts.size() == 1)
      for (const cv::Point& q : pts) cv::circle(area, q, 3 << kShift, Bgr(c.colour), cv::FILLED, cv::LINE_AA, kShift);
  }
  // Legend, top right.
  int lw = 0;
  for (const Curve& c : p.curves) lw = std::max(lw, cv::getTextSize(Ascii(c.label), font, 0.38, 1, nullptr).width);
  const int row = 15, lh = row * static_cast<int>(p.curves.size()) + 6;
  const cv::Rect box = LegendBox(p, x, y, r, {lw + 34, lh});
  cv::rectangle(panel, box, cv::Scalar(255, 255, 255), cv::FILLED);
  cv::rectangle(panel, box, cv::Scalar(200, 200, 200), 1);
  for (size_t i = 0; i < p.curves.size(); ++i) {
    const Curve& c = p.curves[i];
    const int cy = box.y + 11 + row * static_cast<int>(i);
    cv::line(panel, {box.x + 6, cy - 4}, {box.x + 24, cy - 4}, Bgr(c.colour), std::max(2, c.thickness), cv::LINE_AA);
    if (c.markers) cv::circle(panel, {box.x + 15, cy - 4}, 3, Bgr(c.colour), cv::FILLED, cv::LINE_AA);
    cv::putText(panel, Ascii(c.label), {box.x + 29, cy}, font, 0.38, text, 1, cv::LINE_AA);
  }
}

std::string Num1(double v) { return FormatFixed(v, 1); }

std::string PanelSvg(const Panel& p, const Axis& x, const PanelGeometry& g, int index) {
  const Axis y = ValueAxis(p);
  const cv::Rect& r = g.plot;
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << g.w << "\" height=\"" << g.h << "\" viewBox=\"0 0 " << g.w
    << " " << g.h << "\" role=\"img\"><title>" << HtmlEscape(p.title) << "</title>";
  o << "<defs><clipPath id=\"plot" << index << "\"><rect x=\"" << r.x << "\" y=\"" << r.y << "\" width=\"" << r.width
    << "\" height=\"" << r.height << "\"/></clipPath></defs>";
  o << "<text x=\"" << r.x << "\" y=\"18\" class=\"ct\">" << HtmlEscape(p.title) << "</text>";
  o << "<rect x=\"" << r.x << "\" y=\"" << r.y << "\" width=\"" << r.width << "\" height=\"" << r.height
    << "\" fill=\"none\" stroke=\"#999\"/>";
  if (y.empty) {
    o << "<text x=\"" << r.x + r.width / 2 << "\" y=\"" << r.y + r.height / 2
      << "\" class=\"cl\" text-anchor=\"middle\">no values to draw</text></svg>";
    return o.str();
  }
  for (double t : x.ticks) {
    const double px = r.x + x.Frac(t) * (r.width - 1);
    o << "<line x1=\"" << Num1(px) << "\" y1=\"" << r.y << "\" x2=\"" << Num1(px) << "\" y2=\"" << r.y + r.height
      << "\" stroke=\"#e8e8e8\"/><text x=\"" << Num1(px) << "\" y=\"" << r.y + r.height + 16
      << "\" class=\"cl\" text-anchor=\"middle\">" << TickText(t) << "</text>";
  }
  o << "<text x=\"" << r.x + r.width / 2 << "\" y=\"" << g.h - 6 << "\" class=\"cl\" text-anchor=\"middle\">step</text>";
  for (double t : y.ticks) {
    const double py = r.y + (1 - y.Frac(t)) * (r.height - 1);
    o << "<line x1=\"" << r.x << "\" y1=\"" << Num1(py) << "\" x2=\"" << r.x + r.width << "\" y2=\"" << Num1(py)
      << "\" stroke=\"#e8e8e8\"/><text x=\"" << r.x - 6 << "\" y=\"" << Num1(py + 3)
      << "\" class=\"cl\" text-anchor=\"end\">" << TickText(t) << "</text>";
  }
  o << "<g clip-path=\"url(#plot" << index << ")\">";
  for (const Curve& c : p.curves) {
    o << "<polyline data-series=\"" << HtmlEscape(c.label) << "\" fill=\"none\" stroke=\"" << Hex(c.colour)
      << "\" stroke-width=\"" << c.thickness << "\" stroke-linejoin=\"round\" points=\"";
    std::string dots;
    for (size_t i = 0; i < c.points.size(); ++i) {
      const cv::Point2d q = ToPlot(c.points[i], x, y, r);
      const std::string px = Num1(r.x + q.x), py = Num1(r.y + q.y);
      o << (i ? " " : "") << px << "," << py;
      if (c.markers || c.points.size() == 1) dots += "<circle cx=\"" + px + "\" cy=\"" + py + "\" r=\"3\"/>";
    }
    o << "\"><title>" << HtmlEscape(c.label) << "</title></polyline>";
    if (!dots.empty()) o << "<g fill=\"" << Hex(c.colour) << "\">" << dots << "</g>";
  }
  o << "</g>";
  // Legend, top right (text width estimated: 6 px per character at 10 px).
  size_t chars = 0;
  for (const Curve& c : p.curves) chars = std::max(chars, c.label.size());
  const int lw = static_cast<int>(std::min<size_t>(chars, 60)) * 6 + 34, row = 14;
  const int lh = row * static_cast<int>(p.curves.size()) + 6;
  const cv::Rect box = LegendBox(p, x, y, r, {lw, lh});
  const int bx = box.x, by = box.y;
  o << "<rect x=\"" << bx << "\" y=\"" << by << "\" width=\"" << lw << "\" height=\"" << lh
    << "\" fill=\"#fff\" fill-opacity=\"0.9\" stroke=\"#ccc\"/>";
  for (size_t i = 0; i < p.curves.size(); ++i) {
    const Curve& c = p.curves[i];
    const int cy = by + 10 + row * static_cast<int>(i);
    o << "<line x1=\"" << bx + 6 << "\" y1=\"" << cy << "\" x2=\"" << bx + 24 << "\" y2=\"" << cy << "\" stroke=\""
      << Hex(c.colour) << "\" stroke-width=\"" << std::max(2, c.thickness) << "\"/><text x=\"" << bx + 29 << "\" y=\""
      << cy + 3 << "\" class=\"cl\">" << HtmlEscape(c.label) << "</text>";
  }
  o << "</svg>";
  return o.str();
}

Axis RunStepAxis(const std::vector<Panel>& panels) {
  double mn = std::numeric_limits<double>::infinity(), mx = -mn;
  for (const Panel& p : panels)
    for (const Curve& c : p.curves)
      for (const CurvePoint& q : c.points) {
        mn = std::min(mn, q.step);
        mx = std::max(mx, q.step);
      }
  return mn <= mx ? StepAxis(mn, mx) : StepAxis(0, 1);
}

std::string Duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "-";
  const long s = std::lround(seconds);
  char b[48];
  std::snprintf(b, sizeof b, "%ld:%02ld:%02ld", s / 3600, s / 60 % 60, s % 60);
  return b;
}

double LastValue(const Series& s) { return s.empty() ? kNaN : s.back().value; }

void Flatten(const nlohmann::json& j, const std::string& prefix, std::vector<std::pair<std::string, std::string>>& rows) {
  if (j.is_object() && !j.empty()) {
    for (const auto& [k, v] : j.items()) Flatten(v, prefix.empty() ? k : prefix + "." + k, rows);
    return;
  }
  rows.emplace_back(prefix, j.is_string() ? j.get<std::string>()
                                          : j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
}

}  // namespace

TrainingLog ParseTrainingLog(const std::vector<JsonLine>& lines, const std::string& path) {
  TrainingLog log;
  log.path = path;
  double last_train = -std::numeric_limits<double>::infinity();
  std::map<std::string, double> last_val_step;
  for (const JsonLine& line : lines) {
    const nlohmann::json& j = line.value;
    const std::optional<std::string> kind = train::LogLineKind(j);
    if (kind == "train") {
      const train::TrainLogLine r = train::TrainLogLine::FromJson(j);
      ++log.train_lines;
      if (r.step <= last_train) TruncateFrom(log.train, r.step);
      last_train = r.step;
      AddFields(r, log.train);
    } else if (kind == "val") {
      const train::ValLogLine r = train::ValLogLine::FromJson(j);
      ++log.val_lines;
      if (!log.val.count(r.set)) {
        log.val_sets.push_back(r.set);
        last_val_step[r.set] = -std::numeric_limits<double>::infinity();
      }
      std::map<std::string, Series>& series = log.val[r.set];
      if (r.step <= last_val_step[r.set]) TruncateFrom(series, r.step);
      last_val_step[r.set] = r.step;
      AddFields(r, series);
      log.last_val[r.set] = j;
    } else {
      ++log.ignored_lines;
    }
  }
  double mn = std::numeric_limits<double>::infinity(), mx = -mn;
  auto span = [&](const std::map<std::string, Series>& m) {
    for (const auto& [k, s] : m)
      for (const CurvePoint& q : s) {
        mn = std::min(mn, q.step);
        mx = std::max(mx, q.step);
      }
  };
  span(log.train);
  for (const auto& [set, m] : log.val) span(m);
  if (mn <= mx) {
    log.first_step = mn;
    log.last_step = mx;
  }
  return log;
}

TrainingLog ReadTrainingLog(const std::string& log_path) {
  std::error_code ec;
  if (!fs::exists(log_path, ec)) throw FileError(log_path, "missing (is this a training run folder? the trainer writes log.jsonl)");
  const std::vector<JsonLine> lines = ReadJsonLines(log_path, JsonLinesMode::kLenient);
  if (lines.empty()) throw FileError(log_path, "empty: no complete log line yet (has the run done a step?)");
  TrainingLog log = ParseTrainingLog(lines, log_path);
  if (log.train_lines == 0)
    throw FileError(log_path, "no train lines (" + std::to_string(log.val_lines) + " val line(s), " +
                                  std::to_string(log.ignored_lines) + " other line(s))");
  return log;
}

Series RunningMean(const Series& s, int window) {
  if (window <= 1) return s;
  // Prefix sums in long double: exact for small integers, no drift over long series.
  std::vector<long double> prefix(s.size() + 1, 0.0L);
  for (size_t i = 0; i < s.size(); ++i) prefix[i + 1] = prefix[i] + s[i].value;
  Series o(s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    const size_t lo = i + 1 >= static_cast<size_t>(window) ? i + 1 - window : 0;
    o[i] = {s[i].step, static_cast<double>((prefix[i + 1] - prefix[lo]) / static_cast<long double>(i + 1 - lo))};
  }
  return o;
}

int SmoothWindow(int requested, size_t points) {
  if (requested > 0) return requested;
  return static_cast<int>(std::clamp<size_t>(points / 20, 1, 500));
}

Series Decimate(const Series& s, size_t max_points) {
  if (max_points < 4 || s.size() <= max_points) return s;
  // The first and the last point, and between them the min and max of each bucket.
  const size_t inner = s.size() - 2, buckets = (max_points - 2) / 2;
  Series o;
  o.reserve(max_points);
  o.push_back(s.front());
  for (size_t b = 0; b < buckets; ++b) {
    const size_t lo = 1 + inner * b / buckets, hi = 1 + inner * (b + 1) / buckets;
    if (lo == hi) continue;
    size_t imin = lo, imax = lo;
    for (size_t i = lo; i < hi; ++i) {
      if (s[i].value < s[imin].value) imin = i;
      if (s[i].value > s[imax].value) imax = i;
    }
    o.push_back(s[std::min(imin, imax)]);
    if (imin != imax) o.push_back(s[std::max(imin, imax)]);
  }
  o.push_back(s.back());
  return o;
}

Rgb ValSetColour(size_t k) {
  static constexpr Rgb palette[] = {{255, 127, 14}, {44, 160, 44},  {214, 39, 40},  {148, 103, 189}, {140, 86, 75},
                                    {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207},  {0, 0, 0}};
  return palette[k % std::size(palette)];
}

std::vector<Panel> TrainingPanels(const TrainingLog& log, const CurvesOptions& o) {
  size_t n = 0;
  for (const auto& [k, s] : log.train) n = std::max(n, s.size());
  const int window = SmoothWindow(o.smooth, n);
  auto add_train = [&](Panel& p, const char* key, double scale, bool smooth) {
    const auto it = log.train.find(key);
    if (it == log.train.end()) return;
    const Series raw = Scaled(it->second, scale);
    if (smooth && window > 1) {
      Curve r{"train", Visible(raw, p.log_y, o.max_points), kTrainRawColour, false, 1};
      Curve m{"train, mean of " + std::to_string(window), Visible(RunningMean(raw, window), p.log_y, o.max_points),
              kTrainMeanColour, false, 2};
      if (!r.points.empty()) p.curves.push_back(std::move(r));
      if (!m.points.empty()) p.curves.push_back(std::move(m));
    } else {
      Curve c{"train", Visible(raw, p.log_y, o.max_points), kTrainMeanColour, false, 2};
      if (!c.points.empty()) p.curves.push_back(std::move(c));
    }
  };
  auto add_val = [&](Panel& p, const char* key, double scale) {
    for (size_t k = 0; k < log.val_sets.size(); ++k) {
      const std::map<std::string, Series>& m = log.val.at(log.val_sets[k]);
      const auto it = m.find(key);
      if (it == m.end()) continue;
      Curve c{log.val_sets[k], Visible(Scaled(it->second, scale), p.log_y, o.max_points), ValSetColour(k), true, 2};
      if (!c.points.empty()) p.curves.push_back(std::move(c));
    }
  };
  std::vector<Panel> panels(6);
  panels[0] = {"train loss (log scale)", true, {}};
  add_train(panels[0], "loss", 1, true);
  panels[1] = {"EPE (px): train and validation", false, {}};
  add_train(panels[1], "epe", 1, true);
  add_val(panels[1], "epe", 1);
  panels[2] = {"pixels with EPE < 3 px (%)", false, {}};
  add_train(panels[2], "3px", 100, true);
  add_val(panels[2], "3px", 100);
  panels[3] = {"learning rate", false, {}};
  add_train(panels[3], "lr", 1, false);
  panels[4] = {"gradient norm (log scale)", true, {}};
  add_train(panels[4], "grad_norm", 1, true);
  panels[5] = {"throughput (samples/s)", false, {}};
  add_train(panels[5], "samples_per_s", 1, true);
  return panels;
}

cv::Rect CurvesPanelRect(const CurvesOptions& o, int index) {
  const PanelGeometry g = Geometry(o);
  return cv::Rect((index % 3) * g.w, kTitleBar + (index / 3) * g.h, g.w, g.h);
}

cv::Mat3b DrawTrainingCurves(const std::vector<Panel>& panels, const std::string& title, const CurvesOptions& o) {
  const PanelGeometry g = Geometry(o);
  const int rows = std::max<int>(1, (static_cast<int>(panels.size()) + 2) / 3);
  cv::Mat3b img(kTitleBar + rows * g.h, 3 * g.w, cv::Vec3b(255, 255, 255));
  cv::putText(img, Ascii(title), {12, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(30, 30, 30), 1, cv::LINE_AA);
  const Axis x = RunStepAxis(panels);
  for (size_t i = 0; i < panels.size(); ++i) DrawPanel(img, CurvesPanelRect(o, static_cast<int>(i)), panels[i], x, g);
  return img;
}

std::string TrainingCurvesHtml(const TrainingLog& log, const std::vector<Panel>& panels, const std::string& title,
                               const nlohmann::json& config, const std::string& config_note, const CurvesOptions& o) {
  size_t n = 0;
  for (const auto& [k, s] : log.train) n = std::max(n, s.size());
  const int window = SmoothWindow(o.smooth, n);
  const Axis x = RunStepAxis(panels);
  const PanelGeometry g = Geometry(o);
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" << HtmlEscape(title)
    << "</title><style>" << kReportBaseStyle << "</style></head>\n<body>\n";
  h << "<h1>FlowAnything training run</h1><p class=\"path\">" << HtmlEscape(log.path) << "</p>\n";
  const auto time = log.train.find("time");
  h << "<table><tr><th>what</th><th>value</th></tr><tr><td>steps</td><td>" << TickText(log.first_step) << " to "
    << FormatFixed(log.last_step, 0) << "</td></tr><tr><td>log lines</td><td>" << log.train_lines << " train, "
    << log.val_lines << " val" << (log.ignored_lines ? ", " + std::to_string(log.ignored_lines) + " other" : "")
    << "</td></tr><tr><td>time</td><td>" << Duration(time == log.train.end() ? kNaN : LastValue(time->second))
    << "</td></tr><tr><td>running mean</td><td>"
    << (window > 1 ? "over " + std::to_string(window) + " train points" : std::string("none")) << "</td></tr></table>\n";

  h << "<h2>Curves</h2><div class=\"charts\">";
  for (size_t i = 0; i < panels.size(); ++i) h << PanelSvg(panels[i], x, g, static_cast<int>(i));
  h << "</div>\n";

  h << "<h2>Last validation</h2>";
  if (log.val_sets.empty()) {
    h << "<p class=\"note\">No validation lines in the log.</p>\n";
  } else {
    h << "<table><tr><th>set</th><th>step</th><th>EPE (px)</th><th>1px %</th><th>3px %</th><th>5px %</th><th>Fl %</th>"
         "<th>pairs</th><th>best EPE (px)</th><th>at step</th></tr>";
    for (const std::string& set : log.val_sets) {
      const nlohmann::json& j = log.last_val.at(set);
      auto num = [&](const char* k, double scale) {
        return j.contains(k) && j[k].is_number() ? j[k].get<double>() * scale : kNaN;
      };
      double best = kNaN, best_step = kNaN;
      const std::map<std::string, Series>& m = log.val.at(set);
      if (const auto it = m.find("epe"); it != m.end())
        for (const CurvePoint& q : it->second)
          if (std::isnan(best) || q.value < best) best = q.value, best_step = q.step;
      h << "<tr><td>" << HtmlEscape(set) << "</td><td>" << FormatFixed(num("step", 1), 0) << "</td><td>"
        << FormatFixed(num("epe", 1), 3) << "</td><td>" << FormatFixed(num("1px", 100), 2) << "</td><td>"
        << FormatFixed(num("3px", 100), 2) << "</td><td>" << FormatFixed(num("5px", 100), 2) << "</td><td>"
        << FormatFixed(num("fl", 1), 2) << "</td><td>" << FormatFixed(num("pairs", 1), 0) << "</td><td>"
        << FormatFixed(best, 3) << "</td><td>" << FormatFixed(best_step, 0) << "</td></tr>";
    }
    h << "</table>\n";
  }

  h << "<h2>Last train figures</h2><table><tr><th>field</th><th>step</th><th>last</th><th>mean of last "
    << window << "</th><th>min</th><th>max</th></tr>";
  for (const auto& [key, s] : log.train) {
    if (s.empty()) continue;
    double mn = s[0].value, mx = s[0].value, tail = 0;
    for (const CurvePoint& q : s) mn = std::min(mn, q.value), mx = std::max(mx, q.value);
    const size_t k = std::min<size_t>(s.size(), window);
    for (size_t i = s.size() - k; i < s.size(); ++i) tail += s[i].value;
    h << "<tr><td>" << HtmlEscape(key) << "</td><td>" << FormatFixed(s.back().step, 0) << "</td><td>"
      << TickText(s.back().value) << "</td><td>" << TickText(tail / k) << "</td><td>" << TickText(mn) << "</td><td>" << TickText(mx) << "</td></tr>";
  }
  h << "</table>\n";

  h << "<h2>Config</h2>";
  if (!config_note.empty()) h << "<p class=\"note\">" << HtmlEscape(config_note) << "</p>";
  if (!config.is_null()) {
    std::vector<std::pair<std::string, std::string>> rows;
    Flatten(config, "", rows);
    h << "<table><tr><th>setting</th><th>value</th></tr>";
    for (const auto& [k, v] : rows)
      h << "<tr><td>" << HtmlEscape(k.empty() ? "(config)" : k) << "</td><td style=\"text-align:left\">" << HtmlEscape(v)
        << "</td></tr>";
    h << "</table>";
  }
  h << "\n</body></html>\n";
  return h.str();
}

PlotResult PlotTrainingRun(const std::string& run_dir, const std::string& png_path, const std::string& html_path,
                           const CurvesOptions& o) {
  std::error_code ec;
  if (!fs::is_directory(run_dir, ec))
    throw FileError(run_dir, fs::exists(run_dir, ec) ? "not a folder (give the training run's folder)" : "no such folder");
  const fs::path dir(run_dir);
  PlotResult r;
  r.log = ReadTrainingLog((dir / "log.jsonl").string());
  size_t n = 0;
  for (const auto& [k, s] : r.log.train) n = std::max(n, s.size());
  r.smooth_window = SmoothWindow(o.smooth, n);
  r.png = png_path.empty() ? (dir / "curves.png").string() : png_path;
  r.html = html_path.empty() ? (dir / "curves.html").string() : html_path;

  nlohmann::json config;
  std::string note;
  const std::string config_path = (dir / "config.json").string();
  if (fs::exists(config_path, ec)) {
    try {
      const std::vector<unsigned char> bytes = ReadFileBytes(config_path, uint64_t{64} << 20);
      config = nlohmann::json::parse(bytes.begin(), bytes.end());
    } catch (const Error& e) {
      note = e.what();
    } catch (const nlohmann::json::exception&) {
      note = config_path + ": not valid JSON";
    }
  } else {
    note = "No config.json in the run folder.";
  }

  const std::vector<Panel> panels = TrainingPanels(r.log, o);
  const std::string title =
      "FlowAnything training run: " + run_dir + " (step " + FormatFixed(r.log.last_step, 0) + ")";
  const std::vector<unsigned char> png = EncodePng(DrawTrainingCurves(panels, title, o));
  const std::string html = TrainingCurvesHtml(r.log, panels, title, config, note, o);
  WriteFilesAtomically({{r.png, std::string(png.begin(), png.end())}, {r.html, html}});
  return r;
}

}  // namespace fa
