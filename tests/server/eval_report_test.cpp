// hri eval all (server/eval_report.h): the report writer on made-up outcomes (HTML escaping, a
// confusion matrix SVG with one cell per entry, histograms, the thesis column, skipped and
// failed entries), and the CLI on two or three quick tasks with one data folder missing.
#include "server/eval_report.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "tests/test_util.h"

using namespace hri;
using nlohmann::json;

namespace {

size_t count_of(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

EvalReport made_up_report() {
  EvalReport r;
  r.command = "hri eval all --out x";
  r.started = "2026-12-19T00:00:00Z";
  r.seed = 3;
  r.data_root = "../shared/data";
  ReportEntry ok;
  ok.id = "made-up";
  ok.task = "made-up";
  ok.description = "a task <made> up & \"quoted\"";
  ok.command = "hri eval made-up --seed 3";
  ok.data = "nothing";
  ok.split = "none";
  ok.seconds = 1.5;
  ok.outcome.report = "table <script>alert(1)</script> & more\n";
  ok.outcome.metrics = {{"accuracy", "0.750"}, {"clips", "3/4"}, {"label", "<b>bold</b>"}};
  ok.outcome.details = {
      {"confusion", {{"a", {{"a", 2}, {"b", 1}}}, {"b", {{"b", 1}}}, {"c", {{"c", 0}}}}},
      {"gestures",
       json::array({{{"eye_hand", {{"err_deg", 3.0}}}, {"forearm", nullptr}},
                    {{"eye_hand", {{"err_deg", 11.0}}}, {"forearm", {{"err_deg", 4.0}}}}})},
  };
  r.entries.push_back(ok);
  ReportEntry skipped;
  skipped.id = "postures";
  skipped.task = "postures";
  skipped.state = ReportEntry::State::kSkipped;
  skipped.reason = "data folder ../shared/data/ntu-kinect-hand-gestures is missing";
  r.entries.push_back(skipped);
  ReportEntry failed;
  failed.id = "broken";
  failed.task = "broken";
  failed.state = ReportEntry::State::kFailed;
  failed.reason = "NotFound: no <frames>";
  r.entries.push_back(failed);
  return r;
}

}  // namespace

TEST_CASE("eval report: html_escape escapes the five special characters", "[eval_report]") {
  CHECK(html_escape("<a href=\"x\">'&'</a>") ==
        "&lt;a href=&quot;x&quot;&gt;&#39;&amp;&#39;&lt;/a&gt;");
  CHECK(html_escape("plain") == "plain");
}

TEST_CASE("eval report: a confusion matrix SVG has one cell per entry and its counts",
          "[eval_report]") {
  const std::string svg =
      confusion_svg("t <1>", {"one", "two"}, {"one", "two", "<other>"}, {{5, 1, 0}, {2, 7, 3}});
  CHECK(count_of(svg, "<rect class=\"cell\"") == 6);
  CHECK(svg.rfind("<svg xmlns=\"http://www.w3.org/2000/svg\"", 0) == 0);
  CHECK(svg.find("&lt;other&gt;") != std::string::npos);
  CHECK(svg.find("<other>") == std::string::npos);
  CHECK(svg.find(">7</text>") != std::string::npos);
  CHECK(svg.find("t &lt;1&gt;") != std::string::npos);
}

TEST_CASE("eval report: a histogram SVG has one bar per bin", "[eval_report]") {
  // 0..2.5, 2.5..5, 5..7.5, 7.5..10, 10..12.5: five bins for values up to 11.
  const std::string svg = histogram_svg("err", {0.5, 1, 3, 11}, 2.5, "°");
  CHECK(count_of(svg, "<rect class=\"bar\"") == 5);
  const std::string bars = bars_svg("lat", {{"p50_ms", 1.0}, {"p99_ms", 3.0}}, "ms");
  CHECK(count_of(bars, "<rect class=\"bar\"") == 2);
}

TEST_CASE("eval report: the report writer escapes HTML and plots what the details hold",
          "[eval_report]") {
  const EvalReport r = made_up_report();
  const std::string html = report_html(r);
  CHECK(html.find("<script>") == std::string::npos);
  CHECK(html.find("&lt;script&gt;alert(1)&lt;/script&gt; &amp; more") != std::string::npos);
  CHECK(html.find("&lt;b&gt;bold&lt;/b&gt;") != std::string::npos);
  CHECK(html.find("no &lt;frames&gt;") != std::string::npos);
  // The made-up 3 x 3 confusion (rows a, b, c), two angular error histograms, and the thesis's
  // own Table 4-2 (11 x 11) for the skipped postures entry.
  CHECK(count_of(html, "<rect class=\"cell\"") == 9 + 121);
  CHECK(count_of(html, "angular error, eye_hand (2 vectors") == 2);  // <title> and heading
  CHECK(count_of(html, "<svg ") == 4);
  CHECK(html.find("http://") == html.find("http://www.w3.org/2000/svg"));  // no other URL
  CHECK(html.find("<script") == std::string::npos);

  const std::string md = report_markdown(r);
  CHECK(md.find("`made-up: accuracy=0.750 clips=3/4 label=<b>bold</b>`") != std::string::npos);
  CHECK(md.find("| postures | skipped |") == std::string::npos);  // linked id in the summary
  CHECK(md.find("| [postures](#postures) | skipped |") != std::string::npos);
  CHECK(md.find("| [broken](#broken) | failed |") != std::string::npos);
  CHECK(md.find("](plots/made-up-1.svg)") != std::string::npos);
  CHECK(md.find("Speed") != std::string::npos);
  CHECK(md.find("Not run: no `--bench-dir`") != std::string::npos);
  CHECK(md.find("**incomplete**") == std::string::npos);
  EvalReport partial = r;
  partial.complete = false;  // as rewritten after each entry while the run goes on
  CHECK(report_markdown(partial).find("**incomplete**: written after entry 3") !=
        std::string::npos);
  // The thesis column for a skipped entry shows its figure and no value of ours.
  CHECK(md.find("| Table 4-2 | posture accuracy | 0.962 (678/705") != std::string::npos);

  const json j = report_json(r);
  REQUIRE(j["tasks"].size() == 3);
  CHECK(j["tasks"][0]["metrics"]["clips"] == "3/4");
  CHECK(j["tasks"][0]["details"]["confusion"]["a"]["a"] == 2);
  CHECK(j["tasks"][1]["state"] == "skipped");
  CHECK(j["tasks"][2]["state"] == "failed");
  CHECK(j["speed"]["ran"] == false);
}

TEST_CASE("eval report: every thesis figure names a planned entry and a value", "[eval_report]") {
  const auto ids = report_plan_ids();
  for (const auto& f : thesis_figures()) {
    INFO(f.entry << " " << f.table << " " << f.measure);
    CHECK(std::find(ids.begin(), ids.end(), f.entry) != ids.end());
    CHECK(!f.thesis.empty());
    CHECK((f.table.rfind("Table ", 0) == 0 || f.table.rfind("6.3", 0) == 0));
  }
  for (const auto& m : thesis_matrices()) {
    CHECK(std::find(ids.begin(), ids.end(), m.entry) != ids.end());
    REQUIRE(m.cells.size() == m.rows.size());
    for (const auto& row : m.cells) CHECK(row.size() == m.cols.size());
  }
}

TEST_CASE("eval report: write_report writes the three files and the plots", "[eval_report]") {
  test::TempDir dir;
  EvalReport r = made_up_report();
  r.bench_dir = "build/tests/bench";
  BenchEntry b;
  b.name = "bench_stream";
  b.command = "bench_stream --quick";
  b.lines = {
      "bench_stream: subscribers=50 rate=300 p50_ms=0.80 p99_ms=2.10 post_p99_ms=1.00 "
      "goal_p99_ms=20 met"};
  r.benches.push_back(b);
  REQUIRE(write_report(r, dir.path() + "/out").ok());
  for (const char* f : {"report.md", "report.html", "results.json", "plots/made-up-1.svg",
                        "plots/postures-1.svg", "plots/speed-1.svg"})
    CHECK(std::filesystem::exists(dir.path() + "/out/" + f));
  CHECK(count_of(slurp(dir.path() + "/out/plots/speed-1.svg"), "<rect class=\"bar\"") == 3);
  const json j = json::parse(slurp(dir.path() + "/out/results.json"));
  CHECK(j["speed"]["benches"][0]["lines"][0]["values"]["p99_ms"] == "2.10");
}

// The CLI on the data this machine has: --fast, three entries of which one has no data folder.
// The data root is a temporary folder holding links to the shared skin and UTKinect sets only, so
// motion's MSR skeletons are missing there whatever the machine has.
TEST_CASE("eval report: hri eval all --fast on three entries, one without its data",
          "[eval_report][cli]") {
  if (!std::ifstream(HRI_BINARY).good()) {
    WARN("skipped: " HRI_BINARY " is not built (cmake --build build --target hri)");
    return;
  }
  const std::string shared = HRI_SOURCE_DIR "/../shared/data/";
  const bool have = std::filesystem::is_directory(shared + "skin-segmentation") &&
                    std::filesystem::is_directory(shared + "utkinect-action3d-joints");
  if (!have) {
    WARN("skipped: ../shared/data/skin-segmentation or utkinect-action3d-joints is absent");
    return;
  }
  test::TempDir dir;
  std::filesystem::create_directories(dir.path() + "/data");
  for (const char* set : {"skin-segmentation", "utkinect-action3d-joints"})
    std::filesystem::create_directory_symlink(shared + set, dir.path() + "/data/" + set);
  const std::string out = dir.path() + "/report";
  const std::string cmd = "cd " HRI_SOURCE_DIR " && " HRI_BINARY " eval all --out " + out +
                          " --fast --only skin,motion --data-root " + dir.path() + "/data 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  REQUIRE(p);
  std::string log;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p)) log.append(buf, n);
  const int rc = WEXITSTATUS(pclose(p));
  INFO(log);
  CHECK(rc == 0);
  CHECK(log.find("[1/3] skin") != std::string::npos);  // motion has two entries: MSR, UTKinect
  CHECK(log.find("[2/3] motion SKIPPED: data folder") != std::string::npos);

  for (const char* f : {"report.md", "report.html", "results.json"})
    REQUIRE(std::filesystem::exists(out + "/" + f));
  const std::string md = slurp(out + "/report.md");
  const std::string html = slurp(out + "/report.html");
  const json j = json::parse(slurp(out + "/results.json"));
  CHECK(md.find("mode: **fast**") != std::string::npos);
  REQUIRE(j["tasks"].size() == 3);
  CHECK(j["tasks"][0]["id"] == "skin");
  CHECK(j["tasks"][1]["id"] == "motion");
  CHECK(j["tasks"][2]["id"] == "motion-utkinect");
  CHECK(j["tasks"][0]["state"] == "ok");
  CHECK(j["tasks"][1]["state"] == "skipped");
  CHECK(j["tasks"][2]["state"] == "ok");
  CHECK(j["tasks"][1]["reason"].get<std::string>().find("msr-action3d-skeleton is missing") !=
        std::string::npos);
  CHECK(md.find("| [motion](#motion) | skipped |") != std::string::npos);
  for (const auto& t : j["tasks"]) {
    if (t["state"] != "ok") continue;
    INFO(t["id"]);
    // The Markdown carries the task's summary line with every value.
    std::string line = t["task"].get<std::string>() + ":";
    for (const auto& kv : t["metric_order"])
      line += " " + kv[0].get<std::string>() + "=" + kv[1].get<std::string>();
    CHECK(t["summary"] == line);
    CHECK(md.find("- summary: `" + line + "`") != std::string::npos);
    CHECK(t["metric_order"].size() >= 3);
  }
  // The thesis's Table 4-1 beside UTKinect's figure.
  CHECK(md.find("| Table 4-1 | overall recognition rate of the motion gestures | 0.88 (44/50) | " +
                j["tasks"][2]["metrics"]["accuracy"].get<std::string>() + " |") !=
        std::string::npos);
  // Well-formed enough: one document, balanced elements, a confusion matrix (UTKinect's).
  CHECK(html.rfind("<!DOCTYPE html>", 0) == 0);
  CHECK(count_of(html, "</html>") == 1);
  CHECK(count_of(html, "<svg ") >= 1);
  CHECK(count_of(html, "<svg ") == count_of(html, "</svg>"));
  CHECK(count_of(html, "<section") == count_of(html, "</section>"));
  CHECK(count_of(html, "<table>") == count_of(html, "</table>"));
  CHECK(html.find("confusion: rows truth") != std::string::npos);
  CHECK(count_of(html, "<rect class=\"cell\"") >= 4);
  CHECK(html.find("<script") == std::string::npos);
  CHECK(std::filesystem::exists(out + "/plots/motion-utkinect-1.svg"));
  CHECK(std::regex_search(md, std::regex("Not run: no `--bench-dir`")));
}
