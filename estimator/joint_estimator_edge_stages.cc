// The stages of the joint estimate that only edges need: the prefit of the
// located TCPs and the decision on the edge lag (joint_estimator_stages.h).
#include <memory>

#include "estimator/joint_estimator_stages.h"
#include "estimator/observability.h"

namespace beamcal {

Status PrefitLocatedPoints(const Session&, const JointEstimatorOptions& options,
                           JointState* state) {
  if (!state->any_edges || !state->points) return Status::Ok();
  ProblemOptions points_options = state->problem;
  points_options.measurements = MeasurementKind::kPoints;
  points_options.loss = LossType::kNone;
  CalibrationProblem points(*state->points, state->parameters, points_options);
  ceres::Solver::Summary summary;
  JointEstimate prefit;
  // A failed prefit leaves the start as it was: the edge fit may still find
  // its way, and the outlier and fit checks catch it where it does not.
  if (SolveRewhitened(options.solver, &points, &summary, &prefit).ok() &&
      summary.termination_type == ceres::CONVERGENCE) {
    state->parameters = points.Parameters();
    state->estimate.iterations += prefit.iterations;
    state->estimate.initialization += " + located points";
  }
  return Status::Ok();
}

Status DecideEdgeLag(const Session& session, const JointEstimatorOptions& options,
                     JointState* state) {
  // Not with an estimated radius: the layout keeps the radii last.
  if (!state->any_edges || options.estimate_radius) return Status::Ok();
  ProblemOptions with_lag = state->problem;
  with_lag.estimate_edge_lag = true;
  auto problem = std::make_unique<CalibrationProblem>(session, state->parameters, with_lag);
  if (!problem->estimates_edge_lag()) return Status::Ok();
  ObservabilityOptions rank_only = options.observability;
  rank_only.rank_only = true;
  const StatusOr<Observability> observability = AnalyzeObservability(*problem, session, rank_only);
  if (!observability.ok()) return observability.status();
  state->problem.estimate_edge_lag = observability->determined[problem->layout().EdgeLag()];
  if (state->problem.estimate_edge_lag) state->next = std::move(problem);
  return Status::Ok();
}

}  // namespace beamcal
