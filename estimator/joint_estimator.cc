#include "estimator/joint_estimator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "estimator/edge_points.h"
#include "estimator/joint_estimator_stages.h"
#include "glog/logging.h"

namespace beamcal {

JointEstimatorOptions::JointEstimatorOptions() {
  solver.minimizer_type = ceres::TRUST_REGION;
  solver.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = 100;
  solver.function_tolerance = 1e-12;
  solver.parameter_tolerance = 1e-12;
  solver.gradient_tolerance = 1e-14;
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
}

Status JointEstimatorOptions::Check() const {
  std::string solver_error;
  return OptionCheck("JointEstimatorOptions")
      .Greater("loss_scale", loss_scale, 0.0)
      .Greater("outlier_probability", outlier_probability, 0.0)
      .Less("outlier_probability", outlier_probability, 1.0)
      .Greater("max_outlier_fraction", max_outlier_fraction, 0.0)
      .AtMost("max_outlier_fraction", max_outlier_fraction, 1.0)
      .Greater("max_whitened_rms", max_whitened_rms, 0.0)
      .Greater("misfit_probability", misfit_probability, 0.0)
      .Less("misfit_probability", misfit_probability, 1.0)
      .Member("observability", observability.Check())
      .Member("linear", linear.Check())
      .That(solver.IsValid(&solver_error), "solver", solver_error)
      .That(initialization != Initialization::kGiven || initial.has_value(), "initial",
            "missing (initialization is kGiven)");
}

namespace {
double ChiSquareQuantileByBisection(int dof, double probability) {
  // CDFs: chi2_1: erf(sqrt(x/2)); chi2_3: erf(sqrt(x/2)) - sqrt(2x/pi) e^(-x/2).
  auto cdf = [dof](double x) {
    const double e = std::erf(std::sqrt(0.5 * x));
    return dof == 1 ? e : e - std::sqrt(2.0 * x / kPi) * std::exp(-0.5 * x);
  };
  double lo = 0.0, hi = 1.0;
  while (cdf(hi) < probability) hi *= 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-12 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (cdf(mid) < probability ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}
}  // namespace

double ChiSquareQuantile(int dof, double probability) {
  CHECK(dof == 1 || dof == 3) << "dof " << dof;
  CHECK(probability > 0.0 && probability < 1.0);
  // Each outlier round asks for both quantiles at one probability (a
  // bisection of ~40 CDFs each): the last answer per dof and thread is kept.
  thread_local double last_probability[2] = {-1.0, -1.0}, last_quantile[2] = {0.0, 0.0};
  const int k = dof == 1 ? 0 : 1;
  if (probability != last_probability[k]) {
    last_probability[k] = probability;
    last_quantile[k] = ChiSquareQuantileByBisection(dof, probability);
  }
  return last_quantile[k];
}

std::vector<std::optional<Eigen::Vector3d>> InitializationPoints(const Session& session) {
  std::vector<std::optional<Eigen::Vector3d>> points;
  for (const Observation& o : session.observations) {
    if (o.tcp_in_sensor) {
      points.push_back(o.tcp_in_sensor);
    } else {
      points.push_back(FitTcpToEdges(o, session.sensor, session.FindTool(o.tool)->radius));
    }
  }
  return points;
}

StatusOr<CalibrationParameters> InitialEstimate(const Session& session,
                                                const JointEstimatorOptions& options,
                                                std::string* method) {
  if (options.initialization == Initialization::kGiven || AllLocated(session))
    return InitialEstimateFrom(session, session, options, method);
  return InitialEstimateFrom(session, LocatedPointsSession(session), options, method);
}

ResidualSummary SummarizeResiduals(const CalibrationProblem& problem) {
  return SummarizeResiduals(problem, problem.BlockErrorsMm());
}

ResidualSummary SummarizeResiduals(const CalibrationProblem& problem, const BlockVectors& errors) {
  ResidualSummary summary;
  double sum_sq_mm = 0.0;
  for (size_t b = 0; b < problem.blocks().size(); ++b) {
    const CalibrationProblem::Block& block = problem.blocks()[b];
    if (block.prior || !block.active) continue;
    const auto mm = errors[b];
    sum_sq_mm += mm.squaredNorm();
    summary.max = std::max(summary.max, mm.cwiseAbs().maxCoeff());
    summary.count += static_cast<int>(mm.size());
  }
  summary.rms = summary.count ? std::sqrt(sum_sq_mm / summary.count) : 0.0;
  return summary;
}

StatusOr<CalibrationResult> EstimateJoint(const Session& session,
                                          const JointEstimatorOptions& options,
                                          JointEstimate* details) {
  if (Status s = options.Check(); !s.ok()) return s;
  const auto start_time = std::chrono::steady_clock::now();
  StatusOr<JointState> state = PrepareJoint(session, options);
  if (!state.ok()) return state.status();
  using Stage = Status (*)(const Session&, const JointEstimatorOptions&, JointState*);
  for (Stage stage : {InitializeJoint, PrefitLocatedPoints, DecideEdgeLag, EstimateNoiseScale,
                      FitInliers, AnalyzeAndGauge, CheckFit, ComputeJointCovariance}) {
    if (Status s = stage(session, options, &*state); !s.ok()) return s;
  }
  CalibrationResult result = JointResult(session, options, &*state);
  result.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_time)
          .count();
  if (details) {
    state->estimate.drop_point = std::move(state->drop_point);
    state->estimate.drop_edge = std::move(state->drop_edge);
    *details = std::move(state->estimate);
  }
  return result;
}

}  // namespace beamcal
