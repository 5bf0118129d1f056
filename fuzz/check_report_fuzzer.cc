// Fuzzes the check report reader (`beamcal history` reads every report in a
// folder): any bytes must give a report or a clean InvalidInput naming the
// file, never a crash; and what is accepted holds finite numbers only (the
// control chart and the drift test use them as they are).
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "estimator/check_report.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const beamcal::StatusOr<beamcal::CheckReportEntry> report =
      beamcal::ParseCheckReport(text, "fuzz.json");
  if (!report.ok()) {
    if (report.status().code() != beamcal::StatusCode::kInvalidInput) std::abort();
    if (report.status().message().rfind("fuzz.json", 0) != 0) std::abort();
    return 0;
  }
  if (!std::isfinite(report->tolerance_mm) || !std::isfinite(report->created_s)) std::abort();
  for (const beamcal::CheckReportEntry::ToolEntry& tool : report->tools)
    if (!tool.offset_now.allFinite() || !tool.shift_sigma_mm.allFinite()) std::abort();
  return 0;
}
