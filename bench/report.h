// The benchmark's outputs: a Markdown table (with the paper's Tables II and
// III beside ours), summary.csv and trials.csv (FORMAT.md columns first), and
// PNG plots drawn by gnuplot.
#ifndef BEAMCAL_BENCH_REPORT_H_
#define BEAMCAL_BENCH_REPORT_H_

#include <filesystem>
#include <string>
#include <vector>

#include "bench/arc_sweep.h"
#include "bench/monte_carlo.h"
#include "core/status.h"

namespace beamcal {

// Markdown: one table per scenario, then for the "paper" scenario the
// paper's Tables II and III beside the closed forms and the joint estimate.
std::string MarkdownReport(const BenchResult& result, const std::vector<BenchScenario>& scenarios,
                           const std::vector<ArcSweepRow>& arc_sweep, int trials);

// CSV text. NaN (a metric a method does not have) is an empty field.
std::string SummaryCsv(const BenchResult& result);
std::string TrialsCsv(const BenchResult& result);

// Writes summary.csv, trials.csv, report.md and the PNG plots into `dir`
// (which must exist): error_cdf_<scenario>.png per scenario,
// ratio_vs_noise.png when the paper scenario and the noise sweep give two
// noise levels or more,
// fig12_arc_sweep.png when `arc_sweep` is not empty. Plots need gnuplot;
// without it the files but the PNGs are written and the status says so.
Status WriteBenchOutputs(const BenchResult& result, const std::vector<BenchScenario>& scenarios,
                         const std::vector<ArcSweepRow>& arc_sweep, const std::string& markdown,
                         const std::string& dir, bool plots);

// Writes `script` to dir/NAME.gp and runs gnuplot on it in `dir` (also used
// by `beamcal history`).
Status RunGnuplot(const std::filesystem::path& dir, const std::string& name,
                  const std::string& script);

}  // namespace beamcal

#endif  // BEAMCAL_BENCH_REPORT_H_
