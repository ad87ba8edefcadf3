#include "flowanything/report/training_curves.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <regex>

#include "flowanything/io/file.h"
#include "flowanything/io/image_io.h"
#include "flowanything/report/report_util.h"
#include "flowanything/testing/test_data.h"
#include "flowanything/util/error.h"

namespace fs = std::filesystem;

namespace fa {
namespace {

using testing::MakeTempDir;

void WriteText(const std::string& path, const std::string& text) { WriteFileBytes(path, text.data(), text.size()); }

std::string ReadText(const std::string& path) {
  const std::vector<unsigned char> b = ReadFileBytes(path);
  return std::string(b.begin(), b.end());
}

const char* kSintel = "sintel:/data/Sintel";
const char* kKitti = "kitti<2015>";

// Five train lines (step 3 without grad_norm, step 4 with a null loss: a NaN the trainer could not
// write), validation of two sets at steps 2 and 4, and a last line cut short by a kill.
std::string SampleLog() {
  return R"({"kind":"train","step":1,"loss":8,"epe":10,"1px":0.1,"3px":0.2,"5px":0.3,"lr":0.0001,"grad_norm":4,"s_per_step":0.5,"samples_per_s":16,"skipped":0,"time":0.5}
{"kind":"train","step":2,"loss":4,"epe":8,"1px":0.2,"3px":0.4,"5px":0.5,"lr":0.0002,"grad_norm":2,"s_per_step":0.5,"samples_per_s":16,"skipped":0,"time":1.0}
{"kind":"val","step":2,"set":"sintel:/data/Sintel","epe":9.5,"1px":0.15,"3px":0.35,"5px":0.45,"pairs":20}
{"kind":"val","step":2,"set":"kitti<2015>","epe":12,"1px":0.05,"3px":0.25,"5px":0.4,"pairs":10,"fl":60}
{"kind":"train","step":3,"loss":2,"epe":6,"1px":0.3,"3px":0.5,"5px":0.6,"lr":0.0003,"s_per_step":0.4,"samples_per_s":20,"skipped":1,"time":1.4}
{"kind":"train","step":4,"loss":null,"epe":5,"1px":0.4,"3px":0.6,"5px":0.7,"lr":0.0002,"grad_norm":1,"s_per_step":0.4,"samples_per_s":20,"skipped":1,"time":1.8}
{"kind":"val","step":4,"set":"sintel:/data/Sintel","epe":7.25,"1px":0.25,"3px":0.5,"5px":0.6,"pairs":20}
{"kind":"val","step":4,"set":"kitti<2015>","epe":10,"1px":0.1,"3px":0.3,"5px":0.5,"pairs":10,"fl":50}
{"kind":"train","step":5,"loss":1,"epe":4,"1px":0.5,"3px":0.7,"5px":0.8,"lr":0.0001,"grad_norm":0.5,"s_per_step":0.4,"samples_per_s":20,"skipped":1,"time":2.2}
{"kind":"train","step":6,"loss":0.5,"ep)";
}

std::vector<double> Steps(const Series& s) {
  std::vector<double> v;
  for (const CurvePoint& q : s) v.push_back(q.step);
  return v;
}
std::vector<double> Values(const Series& s) {
  std::vector<double> v;
  for (const CurvePoint& q : s) v.push_back(q.value);
  return v;
}

std::string RunWithLog(const std::string& tag, const std::string& log) {
  const std::string d = MakeTempDir(tag);
  WriteText(d + "/log.jsonl", log);
  return d;
}

TEST(TrainingCurves, ParsesSeriesFromALogCutShort) {
  const std::string d = RunWithLog("curves-parse", SampleLog());
  const TrainingLog log = ReadTrainingLog(d + "/log.jsonl");
  EXPECT_EQ(log.train_lines, 5);  // the cut-short sixth is dropped
  EXPECT_EQ(log.val_lines, 4);
  EXPECT_EQ(log.ignored_lines, 0);
  EXPECT_EQ(log.first_step, 1);
  EXPECT_EQ(log.last_step, 5);
  EXPECT_EQ(Steps(log.train.at("loss")), (std::vector<double>{1, 2, 3, 5}));  // step 4's loss is null
  EXPECT_EQ(Values(log.train.at("loss")), (std::vector<double>{8, 4, 2, 1}));
  EXPECT_EQ(Steps(log.train.at("grad_norm")), (std::vector<double>{1, 2, 4, 5}));
  EXPECT_EQ(Values(log.train.at("epe")), (std::vector<double>{10, 8, 6, 5, 4}));
  EXPECT_EQ(Values(log.train.at("lr")), (std::vector<double>{1e-4, 2e-4, 3e-4, 2e-4, 1e-4}));
  EXPECT_EQ(Values(log.train.at("time")), (std::vector<double>{0.5, 1.0, 1.4, 1.8, 2.2}));
  EXPECT_EQ(log.val_sets, (std::vector<std::string>{kSintel, kKitti}));
  EXPECT_EQ(log.val.at(kSintel).at("epe"), (Series{{2, 9.5}, {4, 7.25}}));
  EXPECT_EQ(log.val.at(kKitti).at("3px"), (Series{{2, 0.25}, {4, 0.3}}));
  EXPECT_EQ(log.val.at(kKitti).at("fl"), (Series{{2, 60}, {4, 50}}));
  EXPECT_FALSE(log.val.at(kSintel).count("fl"));
  EXPECT_EQ(log.last_val.at(kKitti)["epe"].get<double>(), 10);
}

TEST(TrainingCurves, AResumedRunReplacesTheStepsItRedoes) {
  std::vector<JsonLine> lines;
  for (auto [step, loss] : std::vector<std::pair<int, double>>{{1, 5}, {2, 4}, {3, 3}, {4, 2}, {3, 2.5}, {4, 1.5}})
    lines.push_back({0, {{"kind", "train"}, {"step", step}, {"loss", loss}}});
  lines.push_back({0, {{"kind", "other"}, {"step", 9}}});
  lines.push_back({0, nlohmann::json::array()});
  const TrainingLog log = ParseTrainingLog(lines);
  EXPECT_EQ(log.train.at("loss"), (Series{{1, 5}, {2, 4}, {3, 2.5}, {4, 1.5}}));
  EXPECT_EQ(log.ignored_lines, 2);
  EXPECT_EQ(log.last_step, 4);
}

TEST(TrainingCurves, RunningMeanIsExact) {
  const Series s{{1, 1}, {2, 2}, {3, 3}, {4, 4}, {5, 5}, {7, 11}};
  EXPECT_EQ(RunningMean(s, 3), (Series{{1, 1}, {2, 1.5}, {3, 2}, {4, 3}, {5, 4}, {7, 20.0 / 3}}));
  EXPECT_EQ(RunningMean(s, 2), (Series{{1, 1}, {2, 1.5}, {3, 2.5}, {4, 3.5}, {5, 4.5}, {7, 8}}));
  EXPECT_EQ(RunningMean(s, 1), s);
  EXPECT_EQ(RunningMean(s, 100).back().value, 26.0 / 6);
  EXPECT_EQ(SmoothWindow(0, 10), 1);
  EXPECT_EQ(SmoothWindow(0, 400), 20);
  EXPECT_EQ(SmoothWindow(0, 1000000), 500);
  EXPECT_EQ(SmoothWindow(7, 10), 7);
}

TEST(TrainingCurves, DecimationKeepsSpikes) {
  Series s;
  for (int i = 0; i < 1000; ++i) s.push_back({double(i), i == 617 ? 100.0 : 1.0 + (i % 7) * 0.01});
  const Series d = Decimate(s, 100);
  EXPECT_LE(d.size(), 100u);
  EXPECT_GE(d.size(), 50u);
  bool spike = false;
  for (size_t i = 0; i < d.size(); ++i) {
    spike |= d[i].step == 617 && d[i].value == 100;
    if (i) {
      EXPECT_LT(d[i - 1].step, d[i].step);
    }
  }
  EXPECT_TRUE(spike);
  EXPECT_EQ(d.front(), s.front());  // the step range is kept
  EXPECT_EQ(d.back(), s.back());
  EXPECT_EQ(Decimate(s, 5000), s);
}

TEST(TrainingCurves, PanelsHoldTheRightCurves) {
  const std::string d = RunWithLog("curves-panels", SampleLog());
  CurvesOptions o;
  o.smooth = 2;
  const std::vector<Panel> panels = TrainingPanels(ReadTrainingLog(d + "/log.jsonl"), o);
  ASSERT_EQ(panels.size(), 6u);
  ASSERT_EQ(panels[0].curves.size(), 2u);  // loss: raw + mean
  EXPECT_TRUE(panels[0].log_y);
  EXPECT_EQ(panels[0].curves[0].colour, kTrainRawColour);
  EXPECT_EQ(panels[0].curves[1].colour, kTrainMeanColour);
  EXPECT_EQ(Values(panels[0].curves[1].points), (std::vector<double>{8, 6, 3, 1.5}));
  ASSERT_EQ(panels[1].curves.size(), 4u);  // EPE: raw, mean, two sets
  EXPECT_EQ(panels[1].curves[2].label, kSintel);
  EXPECT_EQ(panels[1].curves[3].label, kKitti);
  EXPECT_EQ(panels[1].curves[3].colour, ValSetColour(1));
  EXPECT_EQ(Values(panels[2].curves[2].points), (std::vector<double>{35, 50}));  // val 3px in %
  ASSERT_EQ(panels[3].curves.size(), 1u);  // lr: never smoothed
  EXPECT_EQ(panels[3].curves[0].colour, kTrainMeanColour);
}

int CountColour(const cv::Mat3b& img, const cv::Rect& r, const Rgb& c) {
  int n = 0;
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x) n += img(y, x) == cv::Vec3b(c.b, c.g, c.r);
  return n;
}

TEST(TrainingCurves, PngHasThePanelsAndTheirCurves) {
  const std::string d = RunWithLog("curves-png", SampleLog());
  WriteText(d + "/config.json", R"({"model":"raft","optim":{"lr":0.0004,"steps":5}})");
  const PlotResult r = PlotTrainingRun(d);
  EXPECT_EQ(r.png, d + "/curves.png");
  EXPECT_EQ(r.html, d + "/curves.html");
  const cv::Mat img = DecodeImageFile(r.png);
  const CurvesOptions o;
  ASSERT_EQ(img.type(), CV_8UC3);
  ASSERT_EQ(img.cols, 3 * o.panel_width);
  ASSERT_EQ(img.rows, CurvesPanelRect(o, 5).y + o.panel_height);
  const cv::Mat3b bgr = img;
  const cv::Rect loss = CurvesPanelRect(o, 0), epe = CurvesPanelRect(o, 1);
  // 4 train points: the window is 1 (automatic), so the loss is one curve in the dark colour.
  EXPECT_GT(CountColour(bgr, loss, kTrainMeanColour), 100);
  EXPECT_EQ(CountColour(bgr, loss, ValSetColour(0)), 0);
  EXPECT_GT(CountColour(bgr, epe, ValSetColour(0)), 50);  // Sintel's validation EPE
  EXPECT_GT(CountColour(bgr, epe, ValSetColour(1)), 50);  // KITTI's
  // Not blank: most of the picture is white, but a good part is not.
  const int white = CountColour(bgr, cv::Rect(0, 0, bgr.cols, bgr.rows), {255, 255, 255});
  EXPECT_LT(white, 0.97 * bgr.total());
  EXPECT_GT(white, 0.5 * bgr.total());
}

TEST(TrainingCurves, HtmlHasOnePolylinePerCurveAndEscapesNames) {
  const std::string d = RunWithLog("curves-html", SampleLog());
  WriteText(d + "/config.json", R"({"model":"raft<s>","optim":{"lr":0.0004,"steps":5}})");
  CurvesOptions o;
  o.smooth = 2;
  const PlotResult r = PlotTrainingRun(d, d + "/p.png", d + "/p.html", o);
  const std::string html = ReadText(d + "/p.html");
  const std::vector<Panel> panels = TrainingPanels(r.log, o);

  const std::regex polyline("<polyline data-series=\"([^\"]*)\"[^>]*points=\"([^\"]*)\"");
  std::vector<std::pair<std::string, int>> found;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), polyline); it != std::sregex_iterator(); ++it) {
    const std::string pts = (*it)[2];
    const std::regex pair("-?[0-9.]+,-?[0-9.]+");
    found.emplace_back((*it)[1], static_cast<int>(std::distance(std::sregex_iterator(pts.begin(), pts.end(), pair),
                                                                std::sregex_iterator())));
  }
  std::vector<std::pair<std::string, int>> expected;
  for (const Panel& p : panels)
    for (const Curve& c : p.curves) expected.emplace_back(HtmlEscape(c.label), static_cast<int>(c.points.size()));
  EXPECT_EQ(found, expected);
  // Spot checks against the log: loss has 4 points (raw and mean), Sintel's EPE 2.
  ASSERT_GE(found.size(), 6u);
  EXPECT_EQ(found[0], (std::pair<std::string, int>{"train", 4}));
  EXPECT_EQ(found[1], (std::pair<std::string, int>{"train, mean of 2", 4}));
  EXPECT_EQ(found[4], (std::pair<std::string, int>{kSintel, 2}));
  EXPECT_EQ(found[5], (std::pair<std::string, int>{"kitti&lt;2015&gt;", 2}));
  EXPECT_EQ(html.find(kKitti), std::string::npos);
  // Last validation: set, step, EPE, 1px/3px/5px %, Fl %, pairs, best EPE and its step.
  EXPECT_NE(html.find("<tr><td>kitti&lt;2015&gt;</td><td>4</td><td>10.000</td><td>10.00</td><td>30.00</td><td>50.00</td>"
                      "<td>50.00</td><td>10</td><td>10.000</td><td>4</td></tr>"),
            std::string::npos);
  EXPECT_NE(html.find("<tr><td>sintel:/data/Sintel</td><td>4</td><td>7.250</td><td>25.00</td><td>50.00</td><td>60.00</td>"
                      "<td>-</td><td>20</td><td>7.250</td><td>4</td></tr>"),
            std::string::npos);
  EXPECT_NE(html.find("<td>optim.lr</td><td style=\"text-align:left\">0.0004</td>"), std::string::npos);
  EXPECT_NE(html.find("raft&lt;s&gt;"), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_EQ(std::count(html.begin(), html.end(), '\0'), 0);
  size_t svgs = 0;
  for (size_t p = html.find("<svg"); p != std::string::npos; p = html.find("<svg", p + 1)) ++svgs;
  EXPECT_EQ(svgs, 6u);
}

// The message of the fa::Error `f` throws.
template <typename F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(TrainingCurves, BadRunsAreErrorsNamingTheFileAndWriteNothing) {
  const std::string root = MakeTempDir("curves-bad");
  EXPECT_EQ(ErrorOf([&] { PlotTrainingRun(root + "/nope"); }), root + "/nope: no such folder");
  EXPECT_EQ(ErrorOf([&] { PlotTrainingRun(root); }).rfind(root + "/log.jsonl: missing", 0), 0u);
  WriteText(root + "/log.jsonl", "");
  EXPECT_EQ(ErrorOf([&] { PlotTrainingRun(root); }).rfind(root + "/log.jsonl: empty", 0), 0u);
  WriteText(root + "/log.jsonl", R"({"kind":"train","step":1,"lo)");  // only a cut-short line
  EXPECT_EQ(ErrorOf([&] { PlotTrainingRun(root); }).rfind(root + "/log.jsonl: empty", 0), 0u);
  WriteText(root + "/log.jsonl", "{\"kind\":\"val\",\"step\":1,\"set\":\"a\",\"epe\":3}\n");
  EXPECT_EQ(ErrorOf([&] { PlotTrainingRun(root); }), root + "/log.jsonl: no train lines (1 val line(s), 0 other line(s))");
  WriteText(root + "/log.jsonl", "{\"kind\":\"train\",\"step\":1,\"loss\":3}\nnot json\n{\"kind\":\"train\",\"step\":2}\n");
  EXPECT_EQ(ErrorOf([&] { PlotTrainingRun(root); }), root + "/log.jsonl: line 2 is not valid JSON");
  EXPECT_EQ(ErrorOf([&] { PlotTrainingRun(root + "/log.jsonl"); }).rfind(root + "/log.jsonl: not a folder", 0), 0u);
  for (const auto& e : fs::directory_iterator(root)) EXPECT_EQ(e.path().filename(), "log.jsonl");

  // An output that cannot be written: neither file appears, an old PNG stays as it was.
  WriteText(root + "/log.jsonl", SampleLog());
  WriteText(root + "/curves.png", "old");
  EXPECT_EQ(ErrorOf([&] { PlotTrainingRun(root, "", root + "/no/such/dir/c.html"); })
                .rfind(root + "/no/such/dir/c.html: cannot write", 0),
            0u);
  EXPECT_EQ(ReadText(root + "/curves.png"), "old");
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(root)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"curves.png", "log.jsonl"}));
}

TEST(TrainingCurves, OneTrainLineAndNoValidationStillDraw) {
  const std::string d = RunWithLog("curves-one", "{\"kind\":\"train\",\"step\":1,\"loss\":0.7}\n");
  const PlotResult r = PlotTrainingRun(d);
  const cv::Mat3b img = DecodeImageFile(r.png);
  EXPECT_GT(CountColour(img, CurvesPanelRect({}, 0), kTrainMeanColour), 10);  // a dot
  const std::string html = ReadText(r.html);
  EXPECT_NE(html.find("No validation lines"), std::string::npos);
  EXPECT_NE(html.find("No config.json"), std::string::npos);
  EXPECT_NE(html.find("no values to draw"), std::string::npos);  // the panels without fields
}

}  // namespace
}  // namespace fa
