// The check plan: the shortest set of locates that detects a given tool shift
// with a given power against a stored calibration (docs/CHECK.md), and its
// run on a Cell.
#ifndef BEAMCAL_MOTIONS_CHECK_PLAN_H_
#define BEAMCAL_MOTIONS_CHECK_PLAN_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/cell.h"
#include "core/geometry.h"
#include "core/session.h"
#include "core/status.h"
#include "estimator/tool_check.h"
#include "motions/procedure.h"

namespace beamcal {

struct CheckPlanOptions {
  std::string tool;             // Tool to check; empty: the calibration's first.
  double detect_mm = 0.1;       // Tool shift to detect (its worst direction), mm.
  double power = 0.95;          // Probability to detect it.
  double alpha = 0.01;          // Level of the check's test.
  bool separate_sensor = true;  // Also tell a sensor shift (position, 3 dof) from a tool shift.
  int max_locates = 24;         // Longest plan considered.
  // Where the TCP is located, in {S}, and how far the later locates move it
  // (so that a sensor rotation shows), mm; the tilt of the tool about its
  // TCP at the second and third orientation, deg.
  Eigen::Vector3d tcp_in_sensor = Eigen::Vector3d(0.0, 0.0, 40.0);
  double spread_mm = 10.0;
  double tilt_deg = 20.0;
  // Noise of a located coordinate per axis of {S}, mm.
  Eigen::Vector3d sigma_tcp = Eigen::Vector3d::Constant(0.01);
  // The robot's pose noise the check session will declare: the power is
  // the check's with it (a long tool turns its rotation noise into the
  // TCP's, and repeated locates at a pose do not average it).
  std::optional<RobotNoise> robot;
  // Cycle-time model of one locate: a robot move and the locate routine, s.
  double move_s = 2.0;
  double locate_s = 6.0;

  // InvalidInput naming the first field out of its bounds.
  Status Check() const;
};

struct CheckTarget {
  Pose base_from_flange;
  Eigen::Vector3d tcp_in_sensor;  // Expected, from the calibration.
  std::string stage;              // "check-0", ...
};

struct CheckPlan {
  std::string tool;
  // The stored sensor pose and tool offset the targets are built from: where
  // the run expects the tool to be.
  Pose base_from_sensor;
  Eigen::Vector3d tcp_in_flange = Eigen::Vector3d::Zero();
  std::vector<CheckTarget> targets;
  ToolCheckPrediction prediction;
  double power = 0.0;                // Against detect_mm in the worst direction.
  double single_locate_power = 0.0;  // Of the first locate alone (the sensor untested).
  double cycle_time_s = 0.0;
  bool met = false;  // power >= options.power (and the sensor separated if asked).
};

// The candidate sequence: the TCP at tcp_in_sensor with the tool upright,
// tilted towards +x and +y of {S}, then moved by spread_mm about the sensor
// with the tool turned and tilted the other ways, cycling. Built from the
// stored calibration (the robot knows no better).
std::vector<CheckTarget> CheckCandidates(const CalibrationResult& calibration,
                                         const Eigen::Vector3d& tcp_in_flange,
                                         const CheckPlanOptions& options, int count);

// The shortest prefix of the candidates that meets the power (and separates
// the sensor if asked); the longest considered if none does (met = false).
// Fails with InvalidInput for options that fail their Check(), or as
// PredictToolCheck does.
StatusOr<CheckPlan> PlanCheck(const CalibrationResult& calibration,
                              const CheckPlanOptions& options);

// A session holding `sensor`, the calibration's tools and one observation
// per target with tcp_S left out: what PredictToolCheck reads.
Session CheckPlanSession(const CalibrationResult& calibration, const SensorSpec& sensor,
                         const std::string& tool, const std::vector<CheckTarget>& targets);

// Room the check leaves for a shift of the tool or the sensor, mm: before
// each robot move the beams go this far (plus the clearance) below the ball
// as the calibration places it, and a TCP located further than this from its
// expectation stops the run before the next move (a bigger crash is not
// what a check measures: recalibrate).
constexpr double kCheckShiftRoomMm = 2.0;

// Runs the plan on `cell`, the plan's tool mounted, with the safety and the
// log of the calibration procedure (motions/procedure.h, whose options give
// the clearance, the reached-pose limits, two-way scans and the locate
// routine): for each target it lowers the beams below the tool where it is
// and where it goes, moves the flange, checks the reached pose, brings the
// beams' crossing under the expected TCP and locates it. `session` is the
// cell's header (sensor, tools, truth) and the observations of an
// interrupted run of the same plan, if any: those are replayed first (no
// cell operation; each must be of the plan's tool at its target's pose), and
// the run goes on from where they end. The observer sees every step as
// RunProcedure's does; an error it returns stops the run there.
ProcedureResult RunCheckPlan(const CheckPlan& plan, Cell* cell, const Session& session,
                             const ProcedureOptions& options,
                             ProcedureObserver* observer = nullptr);

}  // namespace beamcal

#endif  // BEAMCAL_MOTIONS_CHECK_PLAN_H_
