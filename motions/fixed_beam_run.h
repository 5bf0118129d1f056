// The fixed-beam planner's adaptive run (issue 15, "Planner"; docs/PLANNER.md):
// on a cell whose truth is unknown, the seed at nominal values, the joint
// estimate, the rest planned at the estimate (motions/fixed_beam_plan.h),
// until the estimate's own covariance predicts the target.
#ifndef BEAMCAL_MOTIONS_FIXED_BEAM_RUN_H_
#define BEAMCAL_MOTIONS_FIXED_BEAM_RUN_H_

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "core/cell.h"
#include "core/session.h"
#include "core/status.h"
#include "estimator/calibration_problem.h"
#include "motions/fixed_beam_plan.h"
#include "sim/scenario.h"

namespace beamcal {

// One estimate of the adaptive run.
struct FixedBeamRound {
  int passes = 0;                 // Run so far.
  double predicted_p95_mm = 0.0;  // Of the estimate's own covariance.
  double planned_p95_mm = 0.0;    // What the passes planned after it predict (0: none).
  int planned_passes = 0;
};

struct FixedBeamPlanRun {
  CalibrationParameters estimate;
  Eigen::MatrixXd covariance;  // Of the final joint estimate, mm and rad (JointEstimate).
  std::vector<std::string> labels;
  // Its own covariance's; infinite while the passes leave an unknown
  // undetermined (then not reached).
  double predicted_p95_mm = 0.0;
  // Its own covariance's tool p95 and sensor sigmas (determined false:
  // partial).
  FixedBeamPrecision precision;
  bool reached = false;  // `precision` meets the targets (MeetsTargets at 1).
  int passes = 0;
  double cycle_time_s = 0.0;  // The cell's elapsed time over the run.
  std::vector<FixedBeamRound> rounds;
};

// The adaptive procedure on a cell whose truth is unknown: the seed at the
// nominal values of `nominal` (sensor, tool, its pose and offset), the joint
// estimate, the rest planned at the estimate; repeated until the estimate's
// own covariance predicts p95 <= target_mm or max_passes. `log` holds the
// session header (sensor, tools including `nominal`'s first, by name) and
// receives one observation per pass that met a beam (RunPasses);
// `after_pass` (may be empty) is called after every pass, a non-OK status
// stops the run. A log that already holds passes (a resumed run) keeps
// them: the seed's logged passes are not run again, and the estimate and
// the plan after the seed use every logged pass. Fails when an estimate fails (the session so far
// stays in `log`).
StatusOr<FixedBeamPlanRun> RunFixedBeamPlan(
    const FixedBeamPlanOptions& options, const Scenario& nominal, PassCell* cell, Session* log,
    const std::function<Status(const Session&)>& after_pass = {});

}  // namespace beamcal

#endif  // BEAMCAL_MOTIONS_FIXED_BEAM_RUN_H_
