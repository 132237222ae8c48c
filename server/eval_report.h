// `hri eval all --out DIR`: every registered `hri eval` task on its default data, one report
// (issue 12 "One evaluation report"). Writes DIR/report.md (plots as DIR/plots/*.svg beside it),
// DIR/report.html (self-contained: inline CSS and inline SVG, no script) and DIR/results.json
// (every task's metrics and details, the thesis figures beside them, the benchmarks' lines).
//
// Tasks run in-process, one after another, through eval_tasks() (the functions `hri eval TASK`
// calls). A task whose data folder is missing is *skipped* with the reason; a task that returns
// an error or throws is *failed*; the others still run. The writers below are pure functions of
// an EvalReport so that they can be tested on made-up outcomes. Single-threaded.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

// One figure of the thesis with the metric of ours that measures the same thing. `ours` is a
// metric key of the task's summary line, or a JSON pointer into its details ("/recall/wave_hand");
// empty when no task measures it (the report then says so).
struct ThesisFigure {
  std::string entry;    // report entry id ("postures", "pointing")
  std::string table;    // "Table 4-2", "6.3.2.2"
  std::string measure;  // in words
  std::string thesis;   // the thesis's value as printed there ("76/90", "12°", "0.88")
  std::string ours;     // metric key or details pointer
  std::string note;     // how the two differ (data, protocol), may be empty
};

// Every thesis figure the report stands beside ours (numbers from docs/thesis.txt).
const std::vector<ThesisFigure>& thesis_figures();

// The ids of the report's planned entries (kPlan in eval_report.cpp), in run order.
std::vector<std::string> report_plan_ids();

// A confusion matrix printed in the thesis, shown as a plot beside ours.
struct ThesisMatrix {
  std::string entry, table, title;
  std::vector<std::string> rows, cols;
  std::vector<std::vector<double>> cells;  // counts, rows × cols
};
const std::vector<ThesisMatrix>& thesis_matrices();

struct ReportEntry {
  enum class State { kOk, kSkipped, kFailed };
  std::string id;           // "motion", "motion-utkinect": unique in a report
  std::string task;         // the registered task it ran
  std::string description;  // the task's line from `hri eval list`
  std::string command;      // the equivalent `hri eval …` command line
  std::string data;         // what data, in words
  std::string split;        // which part was fitted and which reported
  State state = State::kOk;
  std::string reason;  // why skipped or failed
  double seconds = 0;  // wall time of the run
  EvalOutcome outcome;
};

struct BenchEntry {
  std::string name;     // executable name, "bench_stop"
  std::string command;  // as run
  int exit_code = 0;    // the process's exit status; 124 when the time limit stopped it
  double seconds = 0;
  std::vector<std::string> lines;  // its summary lines ("bench_stop: p99=… …")
  std::string tail;                // last lines of its output when it failed or printed none
};

struct EvalReport {
  std::string command;     // how the report was made
  std::string started;     // UTC, ISO 8601
  bool fast = false;       // --fast: each task's quick protocol
  std::uint64_t seed = 1;  // handed to every task
  std::string data_root;   // where the datasets were looked for
  double seconds = 0;      // wall time of the whole report
  std::vector<ReportEntry> entries;
  std::optional<std::string> bench_dir;  // absent: the speed section was not run
  std::vector<BenchEntry> benches;
  bool complete = true;  // false while the run is still going (the files are rewritten after
                         // every entry, so a stopped run leaves what it had)
};

// One plot of a report: an inline SVG and what it shows.
struct ReportPlot {
  std::string title;
  std::string svg;
};

std::string html_escape(std::string_view s);

// A confusion matrix: one <rect class="cell"> per cell (rows × cols), shaded by the row's share,
// the count written in it.
std::string confusion_svg(const std::string& title, const std::vector<std::string>& rows,
                          const std::vector<std::string>& cols,
                          const std::vector<std::vector<double>>& cells);

// A histogram of `values` in bins of `bin_width` from 0 (or the minimum when it is negative):
// one <rect class="bar"> per bin.
std::string histogram_svg(const std::string& title, const std::vector<double>& values,
                          double bin_width, const std::string& unit);

// Bars of labelled values (latency percentiles): one <rect class="bar"> per value.
std::string bars_svg(const std::string& title,
                     const std::vector<std::pair<std::string, double>>& values,
                     const std::string& unit);

// The plots the entry's details hold data for: confusion matrices ("confusion" as truth → said →
// count, or rows of counts with "classes"), angular error histograms (pointing), and the thesis's
// own matrices for the same entry.
std::vector<ReportPlot> entry_plots(const ReportEntry& e);

// The plots of the speed section (latency percentiles of the benchmarks that print them).
std::vector<ReportPlot> bench_plots(const std::vector<BenchEntry>& benches);

std::string report_markdown(const EvalReport& r);  // plots linked as plots/<id>-<n>.svg
std::string report_html(const EvalReport& r);
nlohmann::json report_json(const EvalReport& r);

// Writes report.md, report.html, results.json and plots/ into dir (created if missing).
Status write_report(const EvalReport& r, const std::string& dir);

// `hri eval all …` (argv after "all"). Exit code: 0 when no task failed, 1 when one did (or the
// report could not be written), 2 for bad usage.
int run_eval_all(const std::vector<std::string>& args);

}  // namespace hri
