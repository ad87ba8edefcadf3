#include "flowanything/report/dataset_report.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <set>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "flowanything/eval/agreement.h"
#include "flowanything/io/image_codec.h"
#include "flowanything/viz/colour_wheel.h"
#include "flowanything/dataset/dataset_reader.h"
#include "flowanything/report/report_util.h"
#include "flowanything/util/error.h"
#include "flowanything/util/parallel.h"

namespace fa {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct SampleStats {
  std::string id, source;
  int width = 0, height = 0;
  double valid_fraction = 0, occluded_fraction = 0, hole_fraction = 0, flow_mean = 0, flow_max = 0;
  double psnr = kNaN;
  long agreement_pixels = 0;
  std::vector<long> hist;
  nlohmann::json manifest_stats;
  bool stats_match = true;
};

double Get(const nlohmann::json& j, const char* key, double fallback = kNaN) {
  return j.is_object() && j.contains(key) && j[key].is_number() ? j[key].get<double>() : fallback;
}

SampleStats Measure(const LoadedSample& s, const ManifestLine& line) {
  SampleStats st;
  st.id = s.id;
  st.source = line.json.value("source", std::string());
  st.width = s.img1.cols;
  st.height = s.img1.rows;
  const std::vector<double>& edges = FlowMagnitudeBinEdges();
  st.hist.assign(edges.size(), 0);
  long n_valid = 0, n_occ = 0;
  double sum = 0;
  for (int y = 0; y < s.flow.rows; ++y)
    for (int x = 0; x < s.flow.cols; ++x) {
      if (!s.valid(y, x)) continue;
      const double m = std::hypot(static_cast<double>(s.flow(y, x)[0]), static_cast<double>(s.flow(y, x)[1]));
      ++n_valid;
      n_occ += s.occ(y, x) != 0;
      sum += m;
      st.flow_max = std::max(st.flow_max, m);
      const size_t bin = std::upper_bound(edges.begin(), edges.end(), m) - edges.begin() - 1;
      ++st.hist[std::min(bin, edges.size() - 1)];
    }
  const double total = static_cast<double>(s.flow.total());
  st.valid_fraction = n_valid / total;
  st.flow_mean = n_valid ? sum / n_valid : 0;
  st.occluded_fraction = n_valid ? static_cast<double>(n_occ) / n_valid : 0;
  st.hole_fraction = cv::countNonZero(s.hole) / total;
  const cv::Mat1b agree = s.valid & (s.occ == 0);
  st.agreement_pixels = cv::countNonZero(agree);
  st.psnr = AgreementPsnr(s.img1, s.img2, s.flow, s.valid, s.occ);
  // The manifest's own stats (pair_generator's definitions) should match what the files hold; the
  // flow may differ by its file quantisation (1/64 px for KITTI PNGs).
  if (line.json.contains("stats")) {
    st.manifest_stats = line.json["stats"];
    const double fm = Get(st.manifest_stats, "flow_mean"), of = Get(st.manifest_stats, "occluded_fraction"),
                 hf = Get(st.manifest_stats, "hole_fraction");
    auto near = [](double a, double b, double tol) { return std::isnan(a) || std::abs(a - b) <= tol; };
    st.stats_match = near(fm, st.flow_mean, 0.02 + 1e-3 * st.flow_mean) && near(of, st.occluded_fraction, 1e-6) &&
                     near(hf, st.hole_fraction, 1e-6);
  }
  return st;
}

struct Summary {
  double min = kNaN, median = kNaN, mean = kNaN, max = kNaN;
  int count = 0;
};

Summary Summarize(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  Summary s;
  s.count = static_cast<int>(v.size());
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  s.min = v.front();
  s.max = v.back();
  s.median = v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  return s;
}

nlohmann::json SummaryJson(const Summary& s) {
  return {{"count", s.count}, {"min", s.min}, {"median", s.median}, {"mean", s.mean}, {"max", s.max}};
}

// Counts of values in [i/10, (i+1)/10), the last bin closed.
std::vector<long> FractionHistogram(const std::vector<double>& v) {
  std::vector<long> h(10, 0);
  for (double x : v) ++h[std::clamp(static_cast<int>(std::floor(x * 10)), 0, 9)];
  return h;
}

std::string Base64(const std::vector<unsigned char>& b) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string o;
  o.reserve((b.size() + 2) / 3 * 4);
  for (size_t i = 0; i < b.size(); i += 3) {
    const uint32_t n = (b[i] << 16) | (i + 1 < b.size() ? b[i + 1] << 8 : 0) | (i + 2 < b.size() ? b[i + 2] : 0);
    o += t[(n >> 18) & 63];
    o += t[(n >> 12) & 63];
    o += i + 1 < b.size() ? t[(n >> 6) & 63] : '=';
    o += i + 2 < b.size() ? t[n & 63] : '=';
  }
  return o;
}

std::string ImgTag(const cv::Mat3b& img, int width, const std::string& alt) {
  cv::Mat3b small;
  const int h = std::max(1, static_cast<int>(std::lround(img.rows * static_cast<double>(width) / img.cols)));
  cv::resize(img, small, cv::Size(width, h), 0, 0, cv::INTER_AREA);
  const std::vector<unsigned char> jpg = EncodeJpegBytes(small, 85);
  return "<img width=\"" + std::to_string(width) + "\" height=\"" + std::to_string(h) + "\" alt=\"" + HtmlEscape(alt) +
         "\" src=\"data:image/jpeg;base64," + Base64(jpg) + "\">";
}

// A bar chart as inline SVG.
std::string BarChart(const std::string& title, const std::vector<std::string>& labels, const std::vector<double>& values,
                     const std::string& y_label, int decimals) {
  const int w = 560, h = 220, left = 50, bottom = 40, top = 24;
  const double vmax = std::max(1e-12, *std::max_element(values.begin(), values.end()));
  const double bw = static_cast<double>(w - left - 10) / values.size();
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << h << "\" viewBox=\"0 0 " << w << " "
    << h << "\" role=\"img\"><title>" << HtmlEscape(title) << "</title>";
  o << "<text x=\"" << left << "\" y=\"16\" class=\"ct\">" << HtmlEscape(title) << "</text>";
  o << "<line x1=\"" << left << "\" y1=\"" << h - bottom << "\" x2=\"" << w - 10 << "\" y2=\"" << h - bottom
    << "\" stroke=\"#444\"/>";
  o << "<text x=\"4\" y=\"" << top + 10 << "\" class=\"cl\">" << HtmlEscape(FormatFixed(vmax, decimals)) << "</text>";
  o << "<text x=\"4\" y=\"" << h - bottom << "\" class=\"cl\">0</text>";
  o << "<text x=\"4\" y=\"" << h - 6 << "\" class=\"cl\">" << HtmlEscape(y_label) << "</text>";
  for (size_t i = 0; i < values.size(); ++i) {
    const double bh = (h - bottom - top) * values[i] / vmax;
    const double x = left + i * bw;
    o << "<rect x=\"" << FormatFixed(x + 1, 1) << "\" y=\"" << FormatFixed(h - bottom - bh, 1) << "\" width=\"" << FormatFixed(bw - 2, 1)
      << "\" height=\"" << FormatFixed(bh, 1) << "\" fill=\"#3b75af\"><title>" << HtmlEscape(labels[i]) << ": " << FormatFixed(values[i], 4)
      << "</title></rect>";
    o << "<text x=\"" << FormatFixed(x + bw / 2, 1) << "\" y=\"" << h - bottom + 14 << "\" class=\"cl\" text-anchor=\"middle\">"
      << HtmlEscape(labels[i]) << "</text>";
  }
  o << "</svg>";
  return o.str();
}

std::string SummaryRow(const std::string& name, const Summary& s, int decimals, double scale = 1) {
  return "<tr><td>" + HtmlEscape(name) + "</td><td>" + FormatFixed(s.min * scale, decimals) + "</td><td>" +
         FormatFixed(s.median * scale, decimals) + "</td><td>" + FormatFixed(s.mean * scale, decimals) + "</td><td>" +
         FormatFixed(s.max * scale, decimals) + "</td></tr>";
}

double RotationDegrees(const nlohmann::json& r) {
  if (!r.is_array() || r.size() != 9) return kNaN;
  const double tr = r[0].get<double>() + r[4].get<double>() + r[8].get<double>();
  return std::acos(std::clamp((tr - 1) / 2, -1.0, 1.0)) * 180.0 / 3.14159265358979323846;
}

// value -> count, for the settings table.
template <typename F>
std::map<std::string, int> Tally(const std::vector<ManifestLine>& lines, F key) {
  std::map<std::string, int> m;
  for (const ManifestLine& l : lines) ++m[key(l.json)];
  return m;
}

std::string TallyText(const std::map<std::string, int>& m) {
  std::string o;
  int shown = 0;
  for (const auto& [k, n] : m) {
    if (shown++ == 8) {
      o += ", ... (" + std::to_string(m.size()) + " distinct)";
      break;
    }
    if (!o.empty()) o += ", ";
    o += k + " (" + std::to_string(n) + ")";
  }
  return o;
}

std::string JsonText(const nlohmann::json& j, const char* key) {
  if (!j.contains(key)) return "-";
  return j[key].is_string() ? j[key].get<std::string>() : j[key].dump();
}

// Added to kReportBaseStyle (report_util.h): the worst-sample thumbnails.
const char* kSampleStyle = R"(
.sample{background:#fff;border:1px solid #ddd;margin:12px 0;padding:8px}.sample h3{margin:0 0 6px 0;font-size:15px}
.thumbs{display:flex;flex-wrap:wrap;gap:6px}figure{margin:0}figcaption{font-size:11px;color:#555}
)";

const char* kImageCheckScript = R"(<script>
window.addEventListener('load', function () {
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; ++i) if (imgs[i].complete && imgs[i].naturalWidth > 0) ++ok;
  document.getElementById('image-check').textContent = ok + ' of ' + imgs.length + ' images loaded';
  document.body.setAttribute('data-images-loaded', ok + '/' + imgs.length);
});
</script>)";

}  // namespace

const std::vector<double>& FlowMagnitudeBinEdges() {
  static const std::vector<double> e = {0, 0.25, 0.5, 1, 2, 4, 8, 16, 32, 64, 128, 256};
  return e;
}

namespace {

// Every sample measured, and the dataset-wide sums (the first stage of InspectDataset).
struct Inspection {
  std::vector<ManifestLine> lines;
  std::vector<SampleStats> stats;
  std::vector<int> order;  // worst agreement first
  int n_worst = 0;
  std::vector<long> hist;
  std::vector<double> occ, hole, psnr, valid, fmean, fmax;
  long pixels = 0, valid_pixels = 0, mismatched = 0;
  std::set<std::string> sources;
};

Inspection Measure(const std::string& dir, const ReportOptions& opt) {
  Inspection in;
  in.lines = ReadManifest(dir);
  const int n = static_cast<int>(in.lines.size());
  in.stats.resize(n);
  ParallelFor(n, 1, [&](int b, int e) {
    for (int i = b; i < e; ++i) in.stats[i] = Measure(LoadSample(dir, in.lines[i]), in.lines[i]);
  });

  // Worst agreement first; a sample with no pixel to compare (NaN) is worse than any.
  in.order.resize(n);
  std::iota(in.order.begin(), in.order.end(), 0);
  std::stable_sort(in.order.begin(), in.order.end(), [&](int a, int b) {
    const double pa = in.stats[a].psnr, pb = in.stats[b].psnr;
    if (std::isnan(pa) != std::isnan(pb)) return std::isnan(pa);
    return pa < pb;
  });
  in.n_worst = std::clamp(opt.worst, 0, n);

  in.hist.assign(FlowMagnitudeBinEdges().size(), 0);
  for (const SampleStats& s : in.stats) {
    for (size_t k = 0; k < in.hist.size(); ++k) in.hist[k] += s.hist[k];
    in.occ.push_back(s.occluded_fraction);
    in.hole.push_back(s.hole_fraction);
    in.psnr.push_back(s.psnr);
    in.valid.push_back(s.valid_fraction);
    in.fmean.push_back(s.flow_mean);
    in.fmax.push_back(s.flow_max);
    in.pixels += static_cast<long>(s.width) * s.height;
    in.valid_pixels += std::lround(s.valid_fraction * s.width * s.height);
    in.mismatched += !s.stats_match;
    in.sources.insert(s.source);
  }
  return in;
}

// The generation settings the manifest records, tallied over the samples.
struct Settings {
  std::map<std::string, int> sizes, kinds, planes, intrinsics, ranges, sources, roles, flow_files, layout;
  nlohmann::json motion = nlohmann::json::object();
  nlohmann::json json;
};

Settings TallySettings(const std::vector<ManifestLine>& lines) {
  Settings st;
  st.sizes = Tally(lines, [](const nlohmann::json& j) { return JsonText(j, "width") + "x" + JsonText(j, "height"); });
  st.kinds = Tally(lines, [](const nlohmann::json& j) { return JsonText(j, "depth_kind"); });
  st.planes = Tally(lines, [](const nlohmann::json& j) { return JsonText(j, "planes"); });
  st.intrinsics = Tally(lines, [](const nlohmann::json& j) { return JsonText(j, "intrinsics"); });
  st.ranges = Tally(lines, [](const nlohmann::json& j) { return JsonText(j, "disparity_range"); });
  st.sources = Tally(lines, [](const nlohmann::json& j) { return JsonText(j, "source"); });
  st.roles = Tally(lines, [](const nlohmann::json& j) {
    std::string r;
    for (const auto& [k, v] : j["files"].items()) r += (r.empty() ? "" : " ") + k;
    return r;
  });
  st.flow_files = Tally(lines, [](const nlohmann::json& j) {
    const std::string f = j["files"].value("flow", std::string());
    const size_t dot = f.rfind('.');
    return dot == std::string::npos ? std::string("?") : f.substr(dot);
  });
  st.layout = Tally(lines, [](const nlohmann::json& j) {
    const std::string f = j["files"].value("img1", std::string());
    return f.rfind(j["id"].get<std::string>() + "/", 0) == 0 ? std::string("samples") : std::string("flat");
  });
  {
    const char* names[3] = {"tx", "ty", "tz"};
    std::vector<double> comp[3], rot;
    for (const ManifestLine& l : lines) {
      if (l.json.contains("t") && l.json["t"].is_array() && l.json["t"].size() == 3)
        for (int k = 0; k < 3; ++k) comp[k].push_back(l.json["t"][k].get<double>());
      if (l.json.contains("R")) rot.push_back(RotationDegrees(l.json["R"]));
    }
    for (int k = 0; k < 3; ++k) st.motion[names[k]] = SummaryJson(Summarize(comp[k]));
    st.motion["rotation_deg"] = SummaryJson(Summarize(rot));
  }
  auto tally_json = [](const std::map<std::string, int>& m) {
    nlohmann::json j = nlohmann::json::object();
    for (const auto& [k, v] : m) j[k] = v;
    return j;
  };
  st.json = {{"layout", tally_json(st.layout)},         {"flow_file", tally_json(st.flow_files)},
             {"files", tally_json(st.roles)},           {"size", tally_json(st.sizes)},
             {"depth_kind", tally_json(st.kinds)},      {"planes", tally_json(st.planes)},
             {"intrinsics", tally_json(st.intrinsics)}, {"disparity_range", tally_json(st.ranges)},
             {"source", tally_json(st.sources)},        {"motion", st.motion}};
  return st;
}

nlohmann::json ReportJson(const std::string& dir, const Inspection& in, const Settings& st) {
  const int n = static_cast<int>(in.lines.size());
  nlohmann::json j;
  j["dataset"] = dir;
  j["samples"] = n;
  j["source_images"] = in.sources.size();
  j["pixels"] = in.pixels;
  j["valid_pixels"] = in.valid_pixels;
  j["flow_magnitude_histogram"] = {{"edges_px", FlowMagnitudeBinEdges()}, {"counts", in.hist},
                                   {"note", "valid pixels of all samples; bin k is [edges[k], edges[k+1]), the last open"}};
  j["valid_fraction"] = SummaryJson(Summarize(in.valid));
  j["occluded_fraction"] = SummaryJson(Summarize(in.occ));
  j["occluded_fraction"]["histogram"] = FractionHistogram(in.occ);
  j["hole_fraction"] = SummaryJson(Summarize(in.hole));
  j["hole_fraction"]["histogram"] = FractionHistogram(in.hole);
  j["flow_mean"] = SummaryJson(Summarize(in.fmean));
  j["flow_max"] = SummaryJson(Summarize(in.fmax));
  j["agreement_psnr"] = SummaryJson(Summarize(in.psnr));
  j["agreement_psnr"]["note"] =
      "PSNR (peak 255, dB) of img1 against img2 sampled at x + F(x), over valid non-occluded pixels";
  j["manifest_stats_mismatches"] = in.mismatched;
  nlohmann::json worst = nlohmann::json::array();
  for (int k = 0; k < in.n_worst; ++k) worst.push_back(in.stats[in.order[k]].id);
  j["worst"] = worst;
  j["settings"] = st.json;
  nlohmann::json per = nlohmann::json::array();
  for (int i = 0; i < n; ++i) {
    const SampleStats& s = in.stats[i];
    per.push_back({{"id", s.id},
                   {"source", s.source},
                   {"width", s.width},
                   {"height", s.height},
                   {"seed", in.lines[i].json.value("seed", nlohmann::json())},
                   {"psnr", s.psnr},
                   {"agreement_pixels", s.agreement_pixels},
                   {"valid_fraction", s.valid_fraction},
                   {"occluded_fraction", s.occluded_fraction},
                   {"hole_fraction", s.hole_fraction},
                   {"flow_mean", s.flow_mean},
                   {"flow_max", s.flow_max},
                   {"manifest_stats", s.manifest_stats},
                   {"manifest_stats_match", s.stats_match}});
  }
  j["per_sample"] = per;
  return j;
}

// ---- the HTML page, one function per section ----

void HtmlCounts(std::ostream& h, const Inspection& in) {
  h << "<h2>Counts</h2><table><tr><th>what</th><th>value</th></tr>"
    << "<tr><td>samples</td><td>" << in.lines.size() << "</td></tr><tr><td>source images</td><td>" << in.sources.size()
    << "</td></tr>"
    << "<tr><td>pixels</td><td>" << in.pixels << "</td></tr><tr><td>valid flow pixels</td><td>" << in.valid_pixels << " ("
    << FormatFixed(100.0 * in.valid_pixels / std::max(1L, in.pixels), 1) << " %)</td></tr>"
    << "<tr><td>samples whose manifest stats differ from their files</td><td" << (in.mismatched ? " class=\"bad\"" : "")
    << ">" << in.mismatched << "</td></tr></table>\n";
}

void HtmlFlowMagnitude(std::ostream& h, const Inspection& in) {
  const std::vector<double>& edges = FlowMagnitudeBinEdges();
  h << "<h2>Flow magnitude</h2><div class=\"charts\">";
  {
    std::vector<std::string> labels;
    std::vector<double> values;
    const double total = std::max<double>(1, std::accumulate(in.hist.begin(), in.hist.end(), 0.0));
    for (size_t k = 0; k < edges.size(); ++k) {
      labels.push_back(k + 1 < edges.size() ? FormatFixed(edges[k], edges[k] < 1 ? 2 : 0) : ">=" + FormatFixed(edges[k], 0));
      values.push_back(100.0 * in.hist[k] / total);
    }
    h << BarChart("|F| over valid pixels (px, bins from the left edge)", labels, values, "% of pixels", 1);
  }
  h << "</div><table><tr><th>per sample</th><th>min</th><th>median</th><th>mean</th><th>max</th></tr>"
    << SummaryRow("mean |F| (px)", Summarize(in.fmean), 2) << SummaryRow("max |F| (px)", Summarize(in.fmax), 2)
    << "</table>\n";
}

void HtmlFractions(std::ostream& h, const Inspection& in) {
  h << "<h2>Occluded and hole fractions</h2><div class=\"charts\">";
  {
    std::vector<std::string> labels;
    for (int k = 0; k < 10; ++k) labels.push_back(std::to_string(k * 10) + "-" + std::to_string(k * 10 + 10));
    auto as_double = [](const std::vector<long>& v) { return std::vector<double>(v.begin(), v.end()); };
    h << BarChart("occluded fraction of valid pixels (%)", labels, as_double(FractionHistogram(in.occ)), "samples", 0);
    h << BarChart("hole fraction of img2 (%)", labels, as_double(FractionHistogram(in.hole)), "samples", 0);
  }
  h << "</div><table><tr><th>per sample (%)</th><th>min</th><th>median</th><th>mean</th><th>max</th></tr>"
    << SummaryRow("occluded", Summarize(in.occ), 2, 100) << SummaryRow("hole", Summarize(in.hole), 2, 100)
    << SummaryRow("valid", Summarize(in.valid), 2, 100) << "</table>\n";
}

void HtmlAgreement(std::ostream& h, const Inspection& in) {
  h << "<h2>Label/image agreement</h2><p class=\"note\">PSNR (peak 255) of img1 against img2 sampled at x + F(x) "
       "over valid, non-occluded pixels. High means the flow label explains the rendered second frame.</p>";
  {
    const double psnr_edges[] = {0, 15, 20, 25, 30, 35, 40, 45, 50};
    std::vector<std::string> labels;
    std::vector<double> values(std::size(psnr_edges) + 1, 0);
    for (size_t k = 0; k < std::size(psnr_edges); ++k)
      labels.push_back(k + 1 < std::size(psnr_edges) ? FormatFixed(psnr_edges[k], 0) : ">=" + FormatFixed(psnr_edges[k], 0));
    labels.push_back("none");
    for (double p : in.psnr) {
      if (std::isnan(p)) {
        ++values.back();
        continue;
      }
      size_t k = std::upper_bound(std::begin(psnr_edges), std::end(psnr_edges), p) - std::begin(psnr_edges);
      ++values[k == 0 ? 0 : k - 1];
    }
    h << "<div class=\"charts\">" << BarChart("agreement PSNR (dB, bins from the left edge)", labels, values, "samples", 0)
      << "</div>";
  }
  h << "<table><tr><th>PSNR (dB)</th><th>min</th><th>median</th><th>mean</th><th>max</th></tr>"
    << SummaryRow("per sample", Summarize(in.psnr), 2) << "</table>\n";
}

void HtmlWorst(std::ostream& h, const std::string& dir, const Inspection& in, const ReportOptions& opt) {
  h << "<h2>Worst samples</h2><p class=\"note\">The " << in.n_worst
    << " samples with the lowest agreement. Masks: occluded red, hole blue, invalid grey; warp error: |img1 - img2(x + F)| "
       "times 4, pixels not compared dark blue.</p>\n";
  for (int k = 0; k < in.n_worst; ++k) {
    const int i = in.order[k];
    const LoadedSample s = LoadSample(dir, in.lines[i]);
    const cv::Mat3b sheet = SampleSheet(s.img1, s.img2, s.flow, s.valid, s.occ, s.hole);
    const int w = s.img1.cols, hh = s.img1.rows;
    const cv::Mat3b colour = sheet(cv::Rect(0, hh, w, hh)), masks = sheet(cv::Rect(w, hh, w, hh));
    cv::Mat3f warped = WarpToSource(s.img2, s.flow), src;
    s.img1.convertTo(src, CV_32F);
    cv::Mat3f diff;
    cv::absdiff(src, warped, diff);
    cv::Mat3b err;
    diff.convertTo(err, CV_8U, 4.0);
    err.setTo(cv::Scalar(80, 0, 0), (s.valid == 0) | (s.occ != 0));
    const SampleStats& st = in.stats[i];
    h << "<div class=\"sample\"><h3>" << HtmlEscape(st.id) << ": PSNR " << FormatFixed(st.psnr, 2) << " dB, mean |F| "
      << FormatFixed(st.flow_mean, 2) << " px, occluded " << FormatFixed(100 * st.occluded_fraction, 1) << " %, holes "
      << FormatFixed(100 * st.hole_fraction, 1) << " %</h3><div class=\"thumbs\">";
    const std::pair<const char*, const cv::Mat3b*> tiles[] = {
        {"img1", &s.img1}, {"img2", &s.img2}, {"flow", &colour}, {"warp error", &err}, {"masks", &masks}};
    for (const auto& [name, img] : tiles)
      h << "<figure>" << ImgTag(*img, opt.thumb_width, st.id + " " + name) << "<figcaption>" << name << "</figcaption></figure>";
    h << "</div></div>\n";
  }
}

void HtmlSettings(std::ostream& h, const Settings& st) {
  h << "<h2>Generation settings (from manifest.jsonl)</h2><table><tr><th>setting</th><th>values (samples)</th></tr>";
  const std::pair<const char*, const std::map<std::string, int>*> rows[] = {
      {"layout", &st.layout},         {"flow file", &st.flow_files},  {"files", &st.roles},
      {"size", &st.sizes},            {"depth kind", &st.kinds},      {"planes", &st.planes},
      {"intrinsics", &st.intrinsics}, {"disparity range", &st.ranges}, {"source", &st.sources}};
  for (const auto& [name, tally] : rows)
    h << "<tr><td>" << name << "</td><td style=\"text-align:left\">" << HtmlEscape(TallyText(*tally)) << "</td></tr>";
  h << "</table><table><tr><th>motion</th><th>min</th><th>median</th><th>mean</th><th>max</th></tr>";
  for (const char* k : {"tx", "ty", "tz", "rotation_deg"}) {
    const nlohmann::json& m = st.motion[k];
    auto v = [&](const char* f) { return m[f].is_number() ? m[f].get<double>() : kNaN; };
    h << "<tr><td>" << k << "</td><td>" << FormatFixed(v("min"), 4) << "</td><td>" << FormatFixed(v("median"), 4) << "</td><td>"
      << FormatFixed(v("mean"), 4) << "</td><td>" << FormatFixed(v("max"), 4) << "</td></tr>";
  }
  h << "</table>\n";
}

void HtmlAllSamples(std::ostream& h, const Inspection& in, const ReportOptions& opt) {
  const int n = static_cast<int>(in.lines.size());
  h << "<h2>All samples</h2><table><tr><th>id</th><th>seed</th><th>size</th><th>PSNR (dB)</th><th>mean |F|</th>"
       "<th>max |F|</th><th>valid %</th><th>occluded %</th><th>hole %</th><th>t</th><th>rotation (deg)</th><th>manifest stats</th></tr>";
  for (int i = 0; i < std::min(n, opt.max_table_rows); ++i) {
    const SampleStats& s = in.stats[i];
    const nlohmann::json& line = in.lines[i].json;
    std::string t = "-";
    if (line.contains("t") && line["t"].is_array() && line["t"].size() == 3) {
      t.clear();
      for (int k = 0; k < 3; ++k) t += (k ? ", " : "") + FormatFixed(line["t"][k].get<double>(), 3);
    }
    h << "<tr><td>" << HtmlEscape(s.id) << "</td><td>" << HtmlEscape(JsonText(line, "seed")) << "</td><td>" << s.width
      << "x" << s.height << "</td><td>" << FormatFixed(s.psnr, 2) << "</td><td>" << FormatFixed(s.flow_mean, 2) << "</td><td>"
      << FormatFixed(s.flow_max, 2) << "</td><td>" << FormatFixed(100 * s.valid_fraction, 1) << "</td><td>"
      << FormatFixed(100 * s.occluded_fraction, 1) << "</td><td>" << FormatFixed(100 * s.hole_fraction, 1) << "</td><td>" << t
      << "</td><td>" << FormatFixed(RotationDegrees(line.value("R", nlohmann::json())), 3) << "</td><td"
      << (s.stats_match ? ">match" : " class=\"bad\">differ") << "</td></tr>";
  }
  h << "</table>";
  if (n > opt.max_table_rows) h << "<p class=\"note\">" << n - opt.max_table_rows << " more in the JSON report.</p>";
}

std::string ReportHtml(const std::string& dir, const Inspection& in, const Settings& st, const ReportOptions& opt) {
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>FlowAnything dataset report: "
    << HtmlEscape(dir) << "</title><style>" << kReportBaseStyle << kSampleStyle << "</style></head>\n<body>\n";
  h << "<h1>FlowAnything dataset report</h1><p class=\"path\">" << HtmlEscape(dir) << "</p>\n";
  HtmlCounts(h, in);
  HtmlFlowMagnitude(h, in);
  HtmlFractions(h, in);
  HtmlAgreement(h, in);
  HtmlWorst(h, dir, in, opt);
  HtmlSettings(h, st);
  HtmlAllSamples(h, in, opt);
  h << "\n<p id=\"image-check\" class=\"note\">images not checked (needs JavaScript)</p>\n" << kImageCheckScript
    << "\n</body></html>\n";
  return h.str();
}

}  // namespace

// Measure every sample, tally the settings, then write the two reports from those.
DatasetReport InspectDataset(const std::string& dir, const ReportOptions& opt) {
  const Inspection in = Measure(dir, opt);
  const Settings settings = TallySettings(in.lines);
  DatasetReport rep;
  rep.json = ReportJson(dir, in, settings);
  rep.html = ReportHtml(dir, in, settings, opt);
  return rep;
}

}  // namespace fa
