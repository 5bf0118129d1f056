// The stages of the joint estimate (EstimateJoint runs them in order), each
// on its own so that it can be tested and new stages slot in between.
#ifndef BEAMCAL_ESTIMATOR_JOINT_ESTIMATOR_STAGES_H_
#define BEAMCAL_ESTIMATOR_JOINT_ESTIMATOR_STAGES_H_

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/session.h"
#include "core/status.h"
#include "estimator/calibration_problem.h"
#include "estimator/joint_estimator.h"

namespace beamcal {

// What the stages hand on to each other.
struct JointState {
  // Which measurements the session's observations contribute.
  bool any_points = false;
  bool any_edges = false;
  // Options of the residual blocks without outliers: the measurements and the
  // noise levels (given, or found by EstimateNoiseScale).
  ProblemOptions problem;
  // The located TCPs without the edges, where the initialization or the
  // located-points prefit needs them.
  std::optional<Session> points;
  // The current estimate; each stage starts from it and refines it.
  CalibrationParameters parameters;
  // Blocks left out as outliers: per observation, the point and each edge.
  std::vector<bool> drop_point;
  std::vector<std::vector<bool>> drop_edge;
  // The session's problem, built once by FitInliers and reused by the later
  // stages: the inliers active, at `parameters`. Its information J^T J and
  // number of residuals (after AnalyzeAndGauge).
  std::unique_ptr<CalibrationProblem> fit;
  // DecideEdgeLag's problem where it decided to estimate the lag: at
  // `parameters` with `problem`'s options, so that the next stage's solve
  // starts from it rather than building it again (EstimateNoiseScale uses it
  // as it is, FitInliers with its loss set; either takes it).
  std::unique_ptr<CalibrationProblem> next;
  Eigen::MatrixXd information;
  int num_residuals = 0;
  // The details the caller may ask for.
  JointEstimate estimate;

  // `problem` with the outliers left out.
  ProblemOptions InlierOptions() const;
};

// Solves `problem` from its current values; with robot pose noise,
// re-whitened at the solution and solved again until the whitening settles
// (its fixed point is the maximum-likelihood estimate to first order).
Status SolveRewhitened(const ceres::Solver::Options& options, CalibrationProblem* problem,
                       ceres::Solver::Summary* summary, JointEstimate* est);

// Refuses what no stage can use (no observations; edges without a ball or a
// beam width) and sets the measurements and the known noise levels.
StatusOr<JointState> PrepareJoint(const Session& session, const JointEstimatorOptions& options);

// The initial estimate (closed form, linear or given): estimate.initial.
Status InitializeJoint(const Session& session, const JointEstimatorOptions& options,
                       JointState* state);

// With edges: a plain fit on the located points first. An edge residual is a
// distance to a line minus the ball's radius: it folds, and from an algebraic
// start degrees off (the linear start of a minimal plan: 14 deg in the bench)
// the edge fit can settle in a wrong minimum, where every observation looks
// like an outlier. The located points' problem does not fold; its fit puts the
// edge fit in the right basin, at the cost of one small solve.
Status PrefitLocatedPoints(const Session& session, const JointEstimatorOptions& options,
                           JointState* state);

// With edges: whether they determine their lag (beam latency x scan speed,
// BeamEdgeLagError), judged as every unknown is; if so it is estimated (scans
// in both directions determine it, and so do one-way scans along two axes of
// beams crossing at an angle; scans along one axis only do not).
Status DecideEdgeLag(const Session& session, const JointEstimatorOptions& options,
                     JointState* state);

// Unknown noise: one plain fit, then the noise level from its residuals
// (1.4826 x their median absolute value), so that the robust loss and the
// outlier test have a scale.
Status EstimateNoiseScale(const Session& session, const JointEstimatorOptions& options,
                          JointState* state);

// The robust pass and the outlier rounds: outliers by a robust fit, then plain
// least squares on the inliers, every block re-tested against that fit until
// the inlier set settles (plain least squares on everything without a robust
// loss). Refuses a session with more outliers than max_outlier_fraction.
Status FitInliers(const Session& session, const JointEstimatorOptions& options, JointState* state);

// The observability of the inliers' fit, before its convergence: an
// undetermined problem does not converge, and "undetermined" is the answer
// the user can act on. With allow_partial the undetermined directions are held
// by a gauge prior and the rest solved again.
Status AnalyzeAndGauge(const Session& session, const JointEstimatorOptions& options,
                       JointState* state);

// The solver converged and, with a known noise level, the fit matches it
// (else exit 4 naming the likely cause, MisfitStatus).
Status CheckFit(const Session& session, const JointEstimatorOptions& options, JointState* state);

// The covariance of the estimate, scaled by the variance factor where the
// noise was estimated.
Status ComputeJointCovariance(const Session& session, const JointEstimatorOptions& options,
                              JointState* state);

// The result file's fields from the finished state (with the residual of
// each observation and the warnings), and the details' per-observation costs.
CalibrationResult JointResult(const Session& session, const JointEstimatorOptions& options,
                              JointState* state);

// Some edge has a latched flange pose (a fixed-beam unit's).
bool HasLatchedEdges(const Session& session);

// Some edge has a latched flange pose and a flange velocity other than zero there.
bool HasLatchedVelocities(const Session& session);

// Every observation has a located TCP.
bool AllLocated(const Session& session);

// Some observation has a located TCP.
bool AnyLocated(const Session& session);

// An algebraic estimate as the joint problem's start: its sensor pose and
// the offsets of the tools the session does not give.
CalibrationParameters ParametersFrom(const Session& session, const CalibrationResult& estimate);

// The session's located TCPs (fitted to the edges where an observation has
// none) without the edges.
Session LocatedPointsSession(const Session& session);

// The latency the estimate starts from: the session's, and where it is
// estimated, plus what the two-way crossings of latched edges show
// (TwoWayLatencyMs).
double StartLatencyMs(const Session& session, const JointEstimatorOptions& options);

// InitialEstimate() on `with_points`: the session's located TCPs, so that both
// algebraic methods see points (the session itself when every observation has
// one). A session of latched edges alone (a fixed-beam unit) starts from the
// classic method (fixed_beam_classic.h) instead, at StartLatencyMs.
StatusOr<CalibrationParameters> InitialEstimateFrom(const Session& session,
                                                    const Session& with_points,
                                                    const JointEstimatorOptions& options,
                                                    std::string* method);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_JOINT_ESTIMATOR_STAGES_H_
