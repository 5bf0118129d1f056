// beamcal history --reports=DIR [--tool=NAME] [--alpha=0.01] [--out=DIR]
//
// One cell's calibrations (beamcal-result) and check reports (beamcal-check)
// in time order: a table, a control chart per tool (gnuplot PNG: each offset
// component against time with the calibration's 3-sigma band and the
// tolerance) and a drift test over the checks since the last calibration.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "bench/report.h"
#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/format_util.h"
#include "core/session_io.h"
#include "core/utc.h"
#include "estimator/check_report.h"
#include "estimator/tool_check_drift.h"

namespace beamcal::cli {
namespace {

namespace fs = std::filesystem;

struct Entry {
  double time_s = 0.0;
  std::string time, file, kind;  // kind: "calibration" or "check".
  std::string tool;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  Eigen::Vector3d sigma = Eigen::Vector3d::Zero();  // Calibration: its sigma; check: shift sigma.
  std::string verdict;
  double tolerance_mm = 0.0;
};

// The entries of one file; none for a file of another format.
Status ReadEntries(const fs::path& path, std::vector<Entry>* entries) {
  StatusOr<std::string> text = ReadFileToString(path.string(), ReadOptions().max_file_bytes);
  if (!text.ok()) return text.status();
  const nlohmann::json doc = nlohmann::json::parse(*text, nullptr, false);
  if (doc.is_discarded() || !doc.is_object() || !doc.contains("format")) return Status::Ok();
  const std::string name = path.filename().string();
  if (doc["format"] == "beamcal-check") {
    StatusOr<CheckReportEntry> r = ParseCheckReport(*text, path.string());
    if (!r.ok()) return r.status();
    for (const CheckReportEntry::ToolEntry& tool : r->tools)
      entries->push_back({r->created_s, r->created_utc, name, "check", tool.name, tool.offset_now,
                          tool.shift_sigma_mm, tool.verdict, r->tolerance_mm});
  } else if (doc["format"] == "beamcal-result") {
    StatusOr<CalibrationResult> r = ParseResult(*text, path.string());
    if (!r.ok()) return r.status();
    // provenance.created_utc (FORMAT.md Additions); a result without it is
    // placed by its file's modification time.
    double t = 0.0;
    std::string time;
    if (doc.contains("provenance") && doc["provenance"].contains("created_utc") &&
        doc["provenance"]["created_utc"].is_string()) {
      time = doc["provenance"]["created_utc"].get<std::string>();
      StatusOr<double> parsed = ParseUtc(time, path.string() + ": provenance.created_utc");
      if (!parsed.ok()) return parsed.status();
      t = *parsed;
    } else {
      std::error_code ec;
      const auto written = fs::last_write_time(path, ec);
      if (ec) return Status::Failed(path.string() + ": " + ec.message());
      t = static_cast<double>(std::chrono::duration_cast<std::chrono::seconds>(
                                  written - fs::file_time_type::clock::now() +
                                  std::chrono::system_clock::now().time_since_epoch())
                                  .count());
      time = FormatUtc(t) + " (file time)";
    }
    for (const ToolResult& tool : r->tools) {
      if (tool.reference || !tool.sigma[0] || !tool.sigma[1] || !tool.sigma[2]) continue;
      entries->push_back({t, time, name, "calibration", tool.name, tool.offset,
                          Eigen::Vector3d(*tool.sigma[0], *tool.sigma[1], *tool.sigma[2]), "",
                          0.0});
    }
  }
  return Status::Ok();
}

struct ToolHistory {
  std::vector<Entry> entries;          // In time order.
  const Entry* calibration = nullptr;  // The last one.
  std::vector<const Entry*> checks;    // Since it.
  double tolerance_mm = 0.0;
  std::optional<DriftTest> drift;
};

// The checks' independent scatter: a check's shift sigma holds the stored
// calibration's uncertainty, common to every check against it (it moves the
// intercept, not the slope), so it is taken out.
std::vector<DriftPoint> DriftPoints(const ToolHistory& h) {
  std::vector<DriftPoint> points;
  for (const Entry* e : h.checks) {
    DriftPoint p;
    p.time_days = e->time_s / 86400.0;
    p.offset = e->offset;
    const Eigen::Vector3d common =
        h.calibration ? h.calibration->sigma : Eigen::Vector3d::Zero().eval();
    for (int k = 0; k < 3; ++k)
      p.sigma(k) = std::sqrt(std::max(e->sigma(k) * e->sigma(k) - common(k) * common(k),
                                      0.01 * e->sigma(k) * e->sigma(k)));
    points.push_back(p);
  }
  return points;
}

std::string Table(const std::vector<Entry>& entries) {
  std::ostringstream s;
  s << "| time | file | kind | tool | x mm | y mm | z mm | verdict "
       "|\n|---|---|---|---|---|---|---|---|\n";
  for (const Entry& e : entries)
    s << "| " << e.time << " | " << e.file << " | " << e.kind << " | " << e.tool << " | "
      << Fixed(e.offset.x(), 4) << " | " << Fixed(e.offset.y(), 4) << " | "
      << Fixed(e.offset.z(), 4) << " | " << e.verdict << " |\n";
  return s.str();
}

std::string DriftLine(const std::string& tool, const ToolHistory& h, double alpha) {
  std::ostringstream s;
  s << tool << ": ";
  if (!h.drift) {
    s << h.checks.size() << " checks since the last calibration: too few for a drift test (3)\n";
    return s.str();
  }
  const DriftTest& d = *h.drift;
  s << "slope " << Vec3(d.slope_mm_per_day, 5) << " mm/day over " << h.checks.size()
    << " checks, p = " << d.p_value;
  if (d.drifting) {
    s << ": DRIFT (significant at alpha " << alpha << ")";
    if (d.days_to_tolerance && h.tolerance_mm > 0.0)
      s << "; at this rate it leaves the " << h.tolerance_mm << " mm tolerance in "
        << Fixed(*d.days_to_tolerance, 1) << " days: re-teach or find the cause";
  } else {
    s << ": no significant drift";
  }
  s << "\n";
  return s.str();
}

Status ControlChart(const std::string& tool, const ToolHistory& h, const fs::path& dir) {
  const double t0 = h.entries.front().time_s;
  std::ostringstream data;
  for (const Entry& e : h.entries)
    data << (e.time_s - t0) / 86400.0 << " " << e.offset.x() << " " << e.offset.y() << " "
         << e.offset.z() << " " << e.sigma.x() << " " << e.sigma.y() << " " << e.sigma.z() << " "
         << (e.kind == "calibration" ? 1 : 0) << "\n";
  const std::string data_file = "history_" + tool + ".dat";
  BEAMCAL_RETURN_IF_ERROR(WriteFileAtomically((dir / data_file).string(), data.str()));
  std::ostringstream plot;
  plot << "set terminal pngcairo size 900,900\nset output 'history_" << tool << ".png'\n"
       << "set multiplot layout 3,1 title 'tool " << tool << ": offset in {F} against time'\n"
       << "set xlabel 'days since " << h.entries.front().time << "'\nset key outside\n";
  const char* axes = "xyz";
  for (int k = 0; k < 3; ++k) {
    plot << "set ylabel '" << axes[k] << " (mm)'\n";
    std::string lines;
    if (h.calibration) {
      const double c = h.calibration->offset(k), s3 = 3.0 * h.calibration->sigma(k);
      std::ostringstream l;
      l.precision(10);
      l << ", " << c - s3 << " dt 2 lc 'gray' title 'calibration 3 sigma', " << c + s3
        << " dt 2 lc 'gray' notitle";
      if (h.tolerance_mm > 0.0)
        l << ", " << c - h.tolerance_mm << " lc 'red' title 'tolerance', " << c + h.tolerance_mm
          << " lc 'red' notitle";
      lines = l.str();
    }
    plot << "plot '" << data_file << "' using 1:($8==0?$" << 2 + k << ":1/0):" << 5 + k
         << " with yerrorbars pt 7 title 'checks', '' using 1:($8==1?$" << 2 + k
         << ":1/0) with points pt 5 ps 1.5 title 'calibrations'" << lines << "\n";
  }
  plot << "unset multiplot\n";
  return RunGnuplot(dir, "history_" + tool, plot.str());
}

}  // namespace

int RunHistory() {
  if (FLAGS_reports.empty()) return Fail(Status::InvalidInput("--reports=DIR is required"));
  if (!(FLAGS_alpha > 0.0 && FLAGS_alpha < 0.5))
    return Fail(Status::InvalidInput("--alpha: a significance level in (0, 0.5)"));
  std::error_code ec;
  if (!fs::is_directory(FLAGS_reports, ec))
    return Fail(Status::InvalidInput("--reports=" + FLAGS_reports + ": not a folder"));
  if (!FLAGS_out.empty() && !fs::is_directory(FLAGS_out, ec))
    return Fail(Status::InvalidInput("--out=" + FLAGS_out + ": not a folder"));
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(FLAGS_reports, ec))
    if (entry.path().extension() == ".json" && entry.is_regular_file())
      files.push_back(entry.path());
  if (ec) return Fail(Status::Failed(FLAGS_reports + ": " + ec.message()));
  std::sort(files.begin(), files.end());
  std::vector<Entry> entries;
  for (const fs::path& f : files) {
    const Status read = ReadEntries(f, &entries);
    if (!read.ok()) return Fail(read);
  }
  std::stable_sort(entries.begin(), entries.end(),
                   [](const Entry& a, const Entry& b) { return a.time_s < b.time_s; });
  std::map<std::string, ToolHistory> tools;
  for (const Entry& e : entries) {
    if (!FLAGS_tool.empty() && e.tool != FLAGS_tool) continue;
    tools[e.tool].entries.push_back(e);
  }
  if (tools.empty())
    return Fail(Status::InvalidInput("--reports=" + FLAGS_reports +
                                     ": no calibrations or check reports" +
                                     (FLAGS_tool.empty() ? "" : " of tool " + FLAGS_tool)));
  std::vector<Entry> shown;
  std::string drift_lines;
  for (auto& [name, h] : tools) {
    for (const Entry& e : h.entries) {
      shown.push_back(e);
      if (e.kind == "calibration") {
        h.calibration = &e;
        h.checks.clear();
      } else {
        h.checks.push_back(&e);
        h.tolerance_mm = e.tolerance_mm;
      }
    }
    if (h.checks.size() >= 3) {
      const Eigen::Vector3d reference =
          h.calibration ? h.calibration->offset : h.checks.front()->offset;
      StatusOr<DriftTest> d = TestDrift(DriftPoints(h), reference,
                                        h.tolerance_mm > 0.0 ? h.tolerance_mm : 1e300, FLAGS_alpha);
      if (d.ok()) h.drift = *d;
    }
    drift_lines += DriftLine(name, h, FLAGS_alpha);
  }
  std::cout << Table(shown) << "\n" << drift_lines;
  if (!FLAGS_out.empty()) {
    std::ostringstream csv;
    csv << "time_utc,file,kind,tool,x_mm,y_mm,z_mm,sigma_x_mm,sigma_y_mm,sigma_z_mm,verdict\n";
    csv.precision(10);
    for (const Entry& e : shown)
      csv << e.time << "," << e.file << "," << e.kind << "," << e.tool << "," << e.offset.x() << ","
          << e.offset.y() << "," << e.offset.z() << "," << e.sigma.x() << "," << e.sigma.y() << ","
          << e.sigma.z() << "," << e.verdict << "\n";
    const Status written =
        WriteFileAtomically((fs::path(FLAGS_out) / "history.csv").string(), csv.str());
    if (!written.ok()) return Fail(written);
    for (const auto& [name, h] : tools) {
      const Status chart = ControlChart(name, h, FLAGS_out);
      if (!chart.ok()) return Fail(chart);
    }
    std::cout << "wrote " << FLAGS_out << "/history.csv and a chart per tool\n";
  }
  return 0;
}

}  // namespace beamcal::cli
