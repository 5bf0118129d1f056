// The adaptive calibration procedure (DESIGN.md, "Motion planner"): plan a
// robot pose from the estimate so far, check it against the constraints,
// execute it on a Cell (lower the sensor, move the flange, locate the TCP),
// re-estimate, and plan the next. An observer sees every step as it happens
// (the run log saves each locate before the next move), and a run resumes
// from the observations it recorded: they are replayed through the same
// planning, which makes the same decisions from the same data, until they
// run out and the cell takes over.
//
// Two plans: the paper's sequence (start, planar translation, axial
// translation, arc about the vertical through the flange origin as wide as
// the travel allows, reorientation with the tool vertical, small full
// circle) and a minimal sequence (the fewest robot poses, chosen D-optimally
// from candidate poses under the constraints, that determine every unknown
// without a height prior and reach a target precision).
#ifndef BEAMCAL_MOTIONS_PROCEDURE_H_
#define BEAMCAL_MOTIONS_PROCEDURE_H_

#include <Eigen/Core>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "core/cell.h"
#include "core/session.h"
#include "core/status.h"
#include "locate/locate.h"
#include "motions/planning_model.h"

namespace beamcal {

enum class PlanKind { kPaper, kMinimal };
const char* PlanKindName(PlanKind kind);  // "paper", "minimal".
StatusOr<PlanKind> ParsePlanKind(const std::string& name);

struct ProcedureOptions {
  PlanKind plan = PlanKind::kPaper;
  PlanningPrior prior;
  // Predictions are trusted to this many sigma: a pose is planned only if
  // its TCP's k-sigma region stays inside the travel and the locate's
  // search, the sensor is lowered by k sigma before each robot move (the
  // paper's Fig. 12 rule, from the covariance), and a located TCP further
  // than k + 2 sigma from its prediction stops the procedure.
  double sigma_factor = 3.0;
  // The beam plane goes this far below the predicted ball bottom (plus k
  // sigma) before a robot move, mm.
  double clearance_mm = 3.0;
  // The TCP is kept this far inside the planar travel, mm.
  double travel_margin_mm = 2.0;
  // Largest tilt of the tool's shank from the sensor's z axis; the locate
  // routine's planar scans touch only the ball up to asin(0.9) = 64 deg.
  double max_tilt_deg = 55.0;
  // The locate routine's search around the prediction: at least / at most.
  double min_search_radius_mm = 1.0;
  double max_search_radius_mm = 20.0;
  double min_search_height_mm = 5.0;
  double max_search_height_mm = 40.0;
  // A flange move whose reached pose (as the cell reports it) is further than
  // this from the commanded one stops the procedure before the next move:
  // the robot did not go where the plan's safety checks assumed. mm, deg.
  double max_reached_error_mm = 1.0;
  double max_reached_error_deg = 0.5;
  // The first locate's search (the TCP placed by hand near the crossing).
  double start_search_radius_mm = 20.0;
  double start_search_height_mm = 30.0;
  bool two_way = false;  // Scan each way twice.

  // Paper plan.
  double translation_mm = 25.0;  // Planar and axial translations.
  double first_arc_step_deg = 2.0;
  int arc_points = 8;           // Including the pose before the arc.
  double probe_tilt_deg = 3.0;  // First step of the reorientation, to learn t_z.
  // The paper's iteration: the reorientation makes the tool vertical as the
  // first arc's circle fit (Kasa, equations 7-10) sees it, so the small
  // circle's radius is that fit's planar error. False: as the planner's
  // estimate of everything so far sees it (a smaller circle).
  bool reorient_from_first_arc = true;
  int circle_points = 8;  // Of the small full circle.

  // Minimal plan.
  double target_mm = 0.02;  // p95 of the tool offset error |dt| to reach.
  // The plan aims at this fraction of the target, so that the achieved p95
  // over cells stays below it (the prediction is good to a few percent, see
  // tests/procedure_accuracy_test.cc). In (0, 1].
  double target_margin = 0.85;
  int max_robot_poses = 8;
  int max_locates_per_pose = 8;

  // The locate routine, where the cell has none of its own.
  LocateOptions locate;

  // Ok, or InvalidInput naming the first field out of its bounds.
  Status Check() const;
};

// One executed operation, for the plan file and the logs.
struct ExecutedStep {
  enum class Kind { kMoveSensor, kMoveFlange, kLocate };
  Kind kind = Kind::kLocate;
  std::string stage;
  Pose flange;      // kMoveFlange, kLocate: the flange pose.
  SensorAxes axes;  // kMoveSensor: target; kLocate: where the TCP was located.
  Eigen::Vector3d predicted_tcp = Eigen::Vector3d::Zero();    // kLocate: in {S}.
  Eigen::Vector3d predicted_sigma = Eigen::Vector3d::Zero();  // 1-sigma per axis.
  Eigen::Vector3d located_tcp = Eigen::Vector3d::Zero();
  double duration_s = 0.0;
  // kLocate: the observation is one the session held already (a resumed
  // run replays them), not a new measurement.
  bool replayed = false;
  // kLocate: p95 of the predicted |dt| of the tool from the data so far
  // (infinite while they do not determine it).
  double predicted_tool_p95_mm = INFINITY;
};

struct ProcedureResult {
  Session session;  // The skeleton with every successful observation.
  std::vector<ExecutedStep> steps;
  int robot_poses = 0;  // Flange poses at which the TCP was located.
  int locates = 0;
  double cycle_time_s = 0.0;
  // The planner's final estimate and the covariance of its data alone
  // (tangent coordinates of CalibrationProblem: rotation tangent = half
  // angle), i.e. the predicted precision of the plan.
  CalibrationParameters estimate;
  Eigen::MatrixXd predicted_covariance;
  // p95 of the predicted |dt| of the first unknown tool.
  double predicted_tool_p95_mm = 0.0;
  // Ok, or why the procedure stopped early (the session so far is valid).
  Status status;
};

// Sees each executed step. A locate's step comes after the session got its
// observation; an error returned stops the procedure before its next
// operation on the cell (the result's status is that error).
class ProcedureObserver {
 public:
  virtual ~ProcedureObserver() = default;
  virtual Status OnStep(const ExecutedStep& step, const ProcedureResult& so_far) = 0;
};

// The checks every run on a cell makes, shared by the calibration procedure
// and the check plan (motions/check_plan.h):
// - a flange move whose reached pose (as the cell reports it) is further than
//   options.max_reached_error_mm / _deg from the commanded one is Failed,
//   naming `stage` (stop before the next move);
// - logged observation `index` of an interrupted run, replayed in place of a
//   locate of `tool` at `commanded` (nullptr: anywhere, the blind start):
//   InvalidInput unless it is of that tool, has a tcp_S and lies within the
//   same tolerance of the pose (the log is of another plan, options or cell).
Status CheckReachedPose(const Pose& commanded, const Pose& reached, const std::string& stage,
                        const ProcedureOptions& options);
// The approach to a robot pose, as every run on a cell makes it: the beam
// plane lowered to `beams_below` (never raised, never below the travel's
// lowest z), then the beams' crossing brought under `crossing_xy` (in {S}),
// then the flange moved to `flange` and the reached pose checked
// (CheckReachedPose). Every operation made is reported to `record` as its
// step (kMoveSensor, kMoveFlange), and an error it returns stops there.
Status ApproachPose(Cell* cell, double beams_below, const Eigen::Vector2d& crossing_xy,
                    const Pose& flange, const std::string& stage, const ProcedureOptions& options,
                    const std::function<Status(ExecutedStep)>& record);
Status CheckLoggedObservation(const Observation& logged, size_t index, const std::string& tool,
                              const Pose* commanded, const std::string& stage,
                              const ProcedureOptions& options);

// Runs `options.plan` on `cell`, starting where the cell is: the first tool
// mounted, its TCP near the beam crossing. `session` is the session header
// (sensor with sigma_tcp_xyz, tools) and the observations of an interrupted
// run of the same plan, if any: those are replayed (no cell operation) and
// the run goes on from where they end; the robot may have been moved since,
// so the first new pose is approached as any other (sensor lowered first).
// A logged observation that the plan does not reproduce (another pose or
// tool; a different plan or options) stops the run with InvalidInput. The
// result's session extends `session`. `observer` may be null.
ProcedureResult RunProcedure(Cell* cell, const Session& session, const ProcedureOptions& options,
                             ProcedureObserver* observer = nullptr);

}  // namespace beamcal

#endif  // BEAMCAL_MOTIONS_PROCEDURE_H_
