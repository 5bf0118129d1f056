// The check's flags and steps, shared by `check`, `plan`/`simulate
// --plan=check`, `run --plan=check` and `sim-driver` (cli/check.cc,
// cli/check_simulation.cc).
#ifndef BEAMCAL_CLI_CHECK_FLAGS_H_
#define BEAMCAL_CLI_CHECK_FLAGS_H_

#include <Eigen/Core>
#include <string>

#include "core/session.h"
#include "core/status.h"
#include "estimator/tool_check.h"
#include "motions/check_plan.h"
#include "sim/scenario.h"

namespace beamcal::cli {

// --calibration, --session, --tolerance-mm, --alpha, --out, --update: the
// check's options, refused (InvalidInput) before anything is read or run.
StatusOr<ToolCheckOptions> ToolCheckOptionsFromFlags();

// What `beamcal check` does once its options are checked: reads
// --calibration and --session, checks, writes the report (--out, or stdout)
// and --update; 0 for "ok", 5 otherwise, the status' exit code on failure.
int CheckAndReport(const ToolCheckOptions& options);

// --tool-shift (mm in {F}, added to tool `tool` of the scenario, which must
// have it) and --sensor-shift (mm in {B}): the crash on a simulated cell.
Status ApplyShiftFlags(const std::string& tool, Scenario* scenario);

// The noise of one located coordinate a check plan is made for: the sensor's
// sigma_tcp where it is given and positive, else the locate routine's from
// its sigma_edge (0.01 mm where none or 0: a plan for no noise would need no
// locates).
Eigen::Vector3d CheckPlanSigma(const SensorSpec& sensor, bool two_way);

// One line on a check plan: its locates, cycle time, power and whether it
// tells the sensor apart.
std::string CheckPlanSummary(const CheckPlan& plan, const CheckPlanOptions& options);

}  // namespace beamcal::cli

#endif  // BEAMCAL_CLI_CHECK_FLAGS_H_
