// The fixed-beam planner (issue 15, "Planner"): the shortest sequence of
// straight passes through a fixed fork (sim/fixed_beam_cell.h, the driver's
// `pass` request) that determines the sensor frame, the TCP and, if asked,
// the latency, with the TCP to a target precision (p95 of |dt|), and the
// precision it predicts for all of them. The sensor frame has no target of
// its own: it comes out as the tool's passes leave it.
//
// Each candidate pass is simulated noise-free through a FixedBeamCell of the
// cell as far as it is known (nominal values, later the estimate); its
// information is J^T J of its latched edges in the CalibrationProblem the
// joint estimate solves, at the session's sigma_edge. A greedy choice adds
// the pass with the largest decrease of the tool offset's variance per
// second of cycle time (or per pass) until the predicted p95 of |dt| is
// within an aim fraction of the target. docs/PLANNER.md has the rules.
#ifndef BEAMCAL_MOTIONS_FIXED_BEAM_PLAN_H_
#define BEAMCAL_MOTIONS_FIXED_BEAM_PLAN_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/session.h"
#include "core/status.h"
#include "estimator/calibration_problem.h"
#include "sim/fixed_beam_cell.h"
#include "sim/scenario.h"

namespace beamcal {

// The candidate passes: per tool orientation (shank tilted by each of
// tilts_deg from z of {S}, towards `azimuths` directions evenly spread for a
// tilt above 0; turned by each of spins_deg about the shank) crossings at
// every depth and offset, both ways, span_mm each way; and one tip pass.
struct FixedBeamCandidateGrid {
  std::vector<double> tilts_deg{0.0, 20.0};
  int azimuths = 6;
  std::vector<double> spins_deg{0.0, 120.0, 240.0};
  std::vector<double> depths_mm{6.0, 14.0, 22.0};
  std::vector<double> offsets_mm{-3.0, 3.0};
  double span_mm = 25.0;
  double tip_travel_mm = 15.0;
};

struct FixedBeamPlanOptions {
  // The plan ends when the predicted p95 of the tool offset error |dt| is at
  // most aim_fraction * target_mm (the margin keeps the achieved p95 below
  // the target over cells: the prediction is at an estimate, not the
  // truth); the adaptive run stops when its estimate's own covariance
  // predicts at most target_mm. > 0, (0, 1].
  double target_mm = 0.05;
  double aim_fraction = 0.85;
  // Optional targets for the sensor frame: the largest 1-sigma of its
  // rotation (full angle about an axis of {B}, deg) and of its position
  // (per axis of {B}, mm); 0: none. Passes are added until they are met too
  // (the aim fraction applies alike). >= 0.
  double sensor_rotation_sigma_deg = 0.0;
  double sensor_position_sigma_mm = 0.0;
  // Plan for (and estimate) the latency of the latched edges: the seed's
  // first orientation crosses both ways so that it is determined from the
  // start.
  bool estimate_latency = false;
  // At most this many passes in all (the standard pattern has 36). >= the
  // seed's.
  int max_passes = 36;
  // Rank candidates by gain per second of predicted cycle time; false: per
  // pass.
  bool per_second = true;
  double speed_mm_s = 100.0;
  // The cell's time accounting for the prediction (approach speed, settle
  // time; its noise fields are not used).
  FixedBeamCellOptions timing;
  FixedBeamCandidateGrid grid;

  Status Check() const;
};

// What a set of passes predicts at a cell.
struct FixedBeamPrecision {
  bool determined = false;  // Every unknown determined; otherwise nothing below is valid.
  double tool_p95_mm = 0.0;
  Eigen::Matrix3d tool_covariance = Eigen::Matrix3d::Zero();
  // 1-sigma of the sensor frame: full rotation angles in {B} (rad) and
  // position (mm); of the latency (ms) where it is estimated, else 0.
  Eigen::Vector3d sensor_rotation_sigma = Eigen::Vector3d::Zero();
  Eigen::Vector3d sensor_position_sigma = Eigen::Vector3d::Zero();
  double latency_sigma_ms = 0.0;
};

struct FixedBeamPlan {
  std::vector<PlannedPass> passes;  // The seed first.
  int seed_passes = 0;
  FixedBeamPrecision predicted;
  double predicted_cycle_time_s = 0.0;
  bool reaches_target = false;  // Predicted within aim_fraction of the targets (MeetsTargets).
};

// The unknowns of the planner's cell: the nominal sensor pose and tool
// offset of `cell` (its base_from_sensor and first tool), and its latency.
CalibrationParameters NominalParameters(const Scenario& cell);

// The seed: what the classic start (EstimateFixedBeamClassic) and the joint
// estimate need. Three shank orientations, the first two crossing the
// beams at three places not on one line each, the third once (the first
// both ways when the latency is estimated), and last one tip pass.
StatusOr<std::vector<PlannedPass>> FixedBeamSeedPasses(const FixedBeamPlanOptions& options,
                                                       const Scenario& cell);

// The tip pass `tip` moved onto the line of flange positions where the
// tool's axis meets beams 0 and 1, found from the crossings of `session` at
// its orientation (their centres' planes): a nominal cell a few mm off would
// have the shank pass beside the beams. `tip` itself where the crossings
// give no such line.
PlannedPass AimTipPass(const Session& session, const PlannedPass& tip);

// Every candidate of options.grid, laid out at `cell`.
StatusOr<std::vector<PlannedPass>> FixedBeamCandidatePasses(const FixedBeamPlanOptions& options,
                                                            const Scenario& cell);

// Per pass, the information (tangent coordinates of CalibrationProblem:
// rotation half angles, position, the tool's offset, the latency if
// estimated) its noise-free edges at `cell` would add, with the robot's
// pose noise `robot` where the session declares one (a latched edge's path
// noise); zero for a pass that meets no beam.
StatusOr<std::vector<Eigen::MatrixXd>> PassInformation(
    const std::vector<PlannedPass>& passes, const Scenario& cell, bool estimate_latency,
    const std::optional<RobotNoise>& robot = std::nullopt);

// The information of a session's edges at `at` (same coordinates), and
// the metric of its coordinates (ParameterLayout::TangentToMetric) if asked.
StatusOr<Eigen::MatrixXd> SessionInformation(const Session& session,
                                             const CalibrationParameters& at, bool estimate_latency,
                                             Eigen::VectorXd* metric = nullptr);

// The precision the information predicts: not determined where it is
// singular (Jacobi-scaled) or, given the analysis' `metric`
// (ParameterLayout::TangentToMetric), where the joint estimate's
// observability analysis would call a direction undetermined.
FixedBeamPrecision PrecisionOf(const Eigen::MatrixXd& information,
                               const Eigen::VectorXd& metric = Eigen::VectorXd());

// Whether `precision` meets the options' targets scaled by `fraction`
// (aim_fraction for a plan, 1 for an estimate).
bool MeetsTargets(const FixedBeamPlanOptions& options, const FixedBeamPrecision& precision,
                  double fraction);

// The metric of the joint estimate's observability analysis
// (ParameterLayout::TangentToMetric) for the planner's n unknowns (9, or 10
// with the latency): rotations at kLeverArmMm, the latency at the passes'
// speed (what one ms moves an edge, mm).
Eigen::VectorXd PlannerMetric(const FixedBeamPlanOptions& options, int n);

// The cycle time the cell's accounting gives `passes` run in order, s.
double PredictedCycleSeconds(const std::vector<PlannedPass>& passes,
                             const FixedBeamCellOptions& timing);

// Greedy: starting from `information` after passes ending at
// `last` (nullptr: none yet), adds candidates until the aim (and at least
// `min_new`) or `max_new` passes. Returns the indices of the chosen
// candidates in order.
std::vector<int> GreedyPasses(const FixedBeamPlanOptions& options,
                              const std::vector<PlannedPass>& candidates,
                              const std::vector<Eigen::MatrixXd>& candidate_information,
                              Eigen::MatrixXd information, const PlannedPass* last, int max_new,
                              int min_new = 0);

// The offline plan at the nominal cell: the seed and the greedy choice.
StatusOr<FixedBeamPlan> PlanFixedBeam(const FixedBeamPlanOptions& options, const Scenario& nominal);

}  // namespace beamcal

#endif  // BEAMCAL_MOTIONS_FIXED_BEAM_PLAN_H_
