// The check report file (FORMAT.md, "Checking a tool": beamcal-check v1),
// written by `beamcal check` and read by `beamcal history`; the reader is
// fuzzed (fuzz/check_report_fuzzer.cc).
#ifndef BEAMCAL_ESTIMATOR_CHECK_REPORT_H_
#define BEAMCAL_ESTIMATOR_CHECK_REPORT_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/status.h"
#include "estimator/tool_check.h"

namespace beamcal {

// Where the report came from (optional fields, docs/FORMAT_NOTES.md).
struct CheckReportSource {
  std::string calibration_file, calibration_sha256;
  std::string session_file, session_sha256;
  std::string created_utc;  // "2026-12-16T12:00:00Z": the time `history` orders by.
};

StatusOr<std::string> CheckReportToJson(const ToolCheckReport& report,
                                        const CheckReportSource& source);

// What `history` needs of a report.
struct CheckReportEntry {
  std::string created_utc;
  double created_s = 0.0;  // created_utc in seconds since the epoch (core/utc.h)
  std::string verdict;
  double tolerance_mm = 0.0;
  struct ToolEntry {
    std::string name;
    Eigen::Vector3d offset_now = Eigen::Vector3d::Zero();
    Eigen::Vector3d shift_sigma_mm = Eigen::Vector3d::Zero();
    std::string verdict;
  };
  std::vector<ToolEntry> tools;
};

// Fails (InvalidInput, naming the file and the field's path) on a field
// history uses that is missing, of another type, not finite, out of range
// or not one of its values.
StatusOr<CheckReportEntry> ParseCheckReport(const std::string& text, const std::string& name);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_CHECK_REPORT_H_
