#include "motions/fixed_beam_run.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "estimator/fixed_beam_classic.h"
#include "estimator/joint_estimator.h"
#include "motions/planning_model.h"

namespace beamcal {
namespace {

// The cell `nominal` with the estimate's sensor pose, tool offset and
// latency: where the next passes are planned.
Scenario CellAt(const Scenario& nominal, const CalibrationParameters& estimate, int tool) {
  Scenario at = nominal;
  at.base_from_sensor = estimate.base_from_sensor;
  at.tools.front().tcp_in_flange = estimate.tcp_in_flange[tool];
  at.sensor.latency_ms = estimate.latency_ms;
  return at;
}

// The index of the row of the first tool-offset coordinate of `tool` among
// a joint estimate's labels, -1 if absent.
int LabelIndex(const std::vector<std::string>& labels, const std::string& label) {
  for (size_t i = 0; i < labels.size(); ++i)
    if (labels[i] == label) return static_cast<int>(i);
  return -1;
}

// One past the largest k of the log's observations "p<k>" (0 for none).
int NextPassIndex(const Session& log) {
  int next = 0;
  for (const Observation& o : log.observations)
    if (const std::optional<int> k = PassIndex(o.id)) next = std::max(next, *k + 1);
  return next;
}

// The joint estimate of the session so far and its own prediction.
struct RoundEstimate {
  CalibrationParameters parameters;
  Eigen::MatrixXd covariance;
  std::vector<std::string> labels;
  double p95_mm = 0.0;
  // The undetermined directions (Observability::null_space).
  Eigen::MatrixXd null_space;
  // Its own prediction (not determined: partial).
  FixedBeamPrecision precision;
};

// `information` without what it tells along `null_space` (columns
// orthonormal in the metric `metric`): where the joint estimate's geometric
// analysis finds a direction undetermined, the greedy choice must see it so
// (J^T J at a partial estimate can hold a little of it).
Eigen::MatrixXd WithoutNullSpace(const Eigen::MatrixXd& information,
                                 const Eigen::MatrixXd& null_space, const Eigen::VectorXd& metric) {
  if (null_space.cols() == 0) return information;
  const Eigen::MatrixXd v = metric.asDiagonal() * null_space;
  const Eigen::MatrixXd keep = Eigen::MatrixXd::Identity(v.rows(), v.rows()) - v * v.transpose();
  const Eigen::VectorXd inverse = metric.cwiseInverse();
  const Eigen::MatrixXd in_metric = inverse.asDiagonal() * information * inverse.asDiagonal();
  return metric.asDiagonal() * (keep * in_metric * keep) * metric.asDiagonal();
}

// The joint estimate, partial where the passes so far leave directions
// undetermined (the next passes are planned to fill them: its p95 is then
// infinite), started from the classic method or, where that fails (a tip
// pass that missed, a wrong minimum), from the nominal values; where both
// fail, the classic estimate to plan at (p95 infinite).
StatusOr<RoundEstimate> EstimateRound(const FixedBeamPlanOptions& options, const Session& log,
                                      const Scenario& nominal, int tool, int passes) {
  JointEstimatorOptions joint;
  joint.measurements = MeasurementKind::kEdges;
  joint.estimate_latency = options.estimate_latency;
  joint.allow_partial = true;
  JointEstimate details;
  StatusOr<CalibrationResult> result = EstimateJoint(log, joint, &details);
  CalibrationParameters initial = CalibrationParameters::FromSession(log);
  initial.base_from_sensor = nominal.base_from_sensor;
  initial.tcp_in_flange[tool] = nominal.tools.front().tcp_in_flange;
  if (!result.ok()) {
    joint.initialization = Initialization::kGiven;
    joint.initial = initial;
    result = EstimateJoint(log, joint, &details);
  }
  if (!result.ok()) {
    // From both starts into a wrong minimum (a few passes that graze a
    // beam): plan more passes at the classic estimate; the next round's
    // joint estimate has their data too.
    const StatusOr<CalibrationResult> classic = EstimateFixedBeamClassic(log);
    if (!classic.ok())
      return Status(result.status().code(), "the joint estimate after " + std::to_string(passes) +
                                                " passes: " + result.status().message());
    RoundEstimate out;
    out.parameters = initial;
    out.parameters.base_from_sensor = classic->base_from_sensor;
    out.parameters.tcp_in_flange[tool] = classic->tools[tool].offset;
    out.p95_mm = INFINITY;
    return out;
  }
  const std::string& name = log.tools[tool].name;
  const int row = LabelIndex(details.labels, name + ".x");
  if (row < 0) return Status::Unobservable("the joint estimate has no offset of tool " + name);
  RoundEstimate out;
  out.parameters = details.parameters;
  out.covariance = details.covariance;
  out.labels = details.labels;
  out.null_space = details.observability.null_space;
  out.p95_mm = details.observability.complete()
                   ? NormQuantile95(details.covariance.block<3, 3>(row, row))
                   : INFINITY;
  // The covariance is in full rotation angles and mm already.
  out.precision.determined = details.observability.complete();
  out.precision.tool_p95_mm = out.p95_mm;
  out.precision.tool_covariance = details.covariance.block<3, 3>(row, row);
  for (int i = 0; i < 3; ++i) {
    out.precision.sensor_rotation_sigma(i) = std::sqrt(details.covariance(i, i));
    out.precision.sensor_position_sigma(i) = std::sqrt(details.covariance(3 + i, 3 + i));
  }
  return out;
}

// The greedy choice of the next passes at the estimate, after the passes
// of `log` (the last of them `last`).
StatusOr<std::vector<PlannedPass>> ReplanAt(const FixedBeamPlanOptions& options,
                                            const Scenario& nominal, const Session& log,
                                            const RoundEstimate& estimate, int tool,
                                            const PlannedPass& last, int max_new,
                                            double* planned_p95_mm) {
  const Scenario at = CellAt(nominal, estimate.parameters, tool);
  StatusOr<std::vector<PlannedPass>> candidates = FixedBeamCandidatePasses(options, at);
  if (!candidates.ok()) return candidates.status();
  StatusOr<std::vector<Eigen::MatrixXd>> candidate_information =
      PassInformation(*candidates, at, options.estimate_latency, log.robot);
  if (!candidate_information.ok()) return candidate_information.status();
  Eigen::VectorXd metric;
  StatusOr<Eigen::MatrixXd> information =
      SessionInformation(log, estimate.parameters, options.estimate_latency, &metric);
  if (!information.ok()) return information.status();
  if (estimate.null_space.rows() == information->rows())
    *information = WithoutNullSpace(*information, estimate.null_space, metric);
  if (information->rows() != (*candidate_information)[0].rows())
    return Status::Failed("the session's unknowns differ from the planner's");
  // The estimate fell short of the target: at least one more pass, even
  // where the information at the estimate predicts enough.
  const std::vector<int> chosen =
      GreedyPasses(options, *candidates, *candidate_information, *information, &last, max_new, 1);
  std::vector<PlannedPass> next;
  for (int c : chosen) {
    next.push_back((*candidates)[c]);
    *information += (*candidate_information)[c];
  }
  const FixedBeamPrecision predicted =
      PrecisionOf(*information, PlannerMetric(options, static_cast<int>(information->rows())));
  *planned_p95_mm = predicted.determined ? predicted.tool_p95_mm : 0.0;
  return next;
}

}  // namespace

StatusOr<FixedBeamPlanRun> RunFixedBeamPlan(
    const FixedBeamPlanOptions& options, const Scenario& nominal, PassCell* cell, Session* log,
    const std::function<Status(const Session&)>& after_pass) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  if (nominal.tools.empty()) return Status::InvalidInput("the planner's cell has no tool");
  const std::string tool = nominal.tools.front().name;
  const Tool* logged = log->FindTool(tool);
  if (!logged) return Status::InvalidInput("the run's session has no tool \"" + tool + "\"");
  const int tool_index = static_cast<int>(logged - log->tools.data());

  StatusOr<std::vector<PlannedPass>> seed = FixedBeamSeedPasses(options, nominal);
  if (!seed.ok()) return seed.status();
  if (static_cast<int>(seed->size()) > options.max_passes)
    return Status::InvalidInput("FixedBeamPlanOptions: max_passes below the seed's " +
                                std::to_string(seed->size()));
  const double start_s = cell->ElapsedSeconds();
  // Pass indices continue over the rounds, so that observation ids stay
  // unique and name the pass.
  int run = 0;
  std::vector<PlannedPass> crossings(seed->begin(), seed->end() - 1);
  BEAMCAL_RETURN_IF_ERROR(RunPasses(crossings, tool, cell, log, run, after_pass));
  run += static_cast<int>(crossings.size());
  PlannedPass last = AimTipPass(*log, seed->back());
  BEAMCAL_RETURN_IF_ERROR(RunPasses({last}, tool, cell, log, run, after_pass));
  // A resumed run's log may hold passes of later rounds: they are data like
  // the rest, and the next passes are numbered after them.
  run = std::max(run + 1, NextPassIndex(*log));

  FixedBeamPlanRun out;
  while (true) {
    StatusOr<RoundEstimate> estimate = EstimateRound(options, *log, nominal, tool_index, run);
    if (!estimate.ok()) return estimate.status();
    FixedBeamRound round;
    round.passes = run;
    round.predicted_p95_mm = estimate->p95_mm;
    out.estimate = estimate->parameters;
    out.covariance = estimate->covariance;
    out.labels = estimate->labels;
    out.predicted_p95_mm = estimate->p95_mm;
    out.precision = estimate->precision;
    out.reached = MeetsTargets(options, estimate->precision, 1.0);
    if (out.reached || run >= options.max_passes) {
      out.rounds.push_back(round);
      break;
    }
    StatusOr<std::vector<PlannedPass>> next =
        ReplanAt(options, nominal, *log, *estimate, tool_index, last, options.max_passes - run,
                 &round.planned_p95_mm);
    if (!next.ok()) return next.status();
    round.planned_passes = static_cast<int>(next->size());
    out.rounds.push_back(round);
    if (next->empty()) break;  // Nothing adds information.
    BEAMCAL_RETURN_IF_ERROR(RunPasses(*next, tool, cell, log, run, after_pass));
    run += static_cast<int>(next->size());
    last = next->back();
  }
  out.passes = run;
  out.cycle_time_s = cell->ElapsedSeconds() - start_s;
  return out;
}

}  // namespace beamcal
