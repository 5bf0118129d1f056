// Human-readable text of results, for the terminal.
#ifndef BEAMCAL_CLI_SUMMARY_H_
#define BEAMCAL_CLI_SUMMARY_H_

#include <string>

#include "core/session.h"

namespace beamcal::cli {

// A few lines: method, pose with sigmas, tool offsets, residuals, truth error.
std::string ResultSummary(const std::string& name, const CalibrationResult& result);

}  // namespace beamcal::cli

#endif  // BEAMCAL_CLI_SUMMARY_H_
