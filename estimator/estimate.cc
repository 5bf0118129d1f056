#include "estimator/estimate.h"

#include <chrono>
#include <cmath>

#include "estimator/closed_form.h"
#include "estimator/covariance.h"
#include "estimator/fit_report.h"
#include "estimator/fixed_beam_classic.h"
#include "estimator/joint_estimator_stages.h"
#include "estimator/noise_components.h"
#include "estimator/observability.h"

namespace beamcal {

const char* MethodName(Method method) {
  switch (method) {
    case Method::kJoint:
      return "joint";
    case Method::kJointEdges:
      return "joint-edges";
    case Method::kClosedForm:
      return "closed-form";
    case Method::kClosedFormHyper:
      return "closed-form-hyper";
    case Method::kLinear:
      return "linear";
    case Method::kClassic:
      return "classic";
  }
  return "";
}

StatusOr<Method> ParseMethod(const std::string& name) {
  for (Method m : {Method::kJoint, Method::kJointEdges, Method::kClosedForm,
                   Method::kClosedFormHyper, Method::kLinear, Method::kClassic})
    if (name == MethodName(m)) return m;
  return Status::InvalidInput(
      "unknown method \"" + name +
      "\" (joint, joint-edges, closed-form, closed-form-hyper, linear, classic)");
}

namespace {

// Every number a result file would hold. ResultToJson refuses non-finite
// numbers too, but as a write failure after the summary was printed; a
// non-finite estimate is a failed estimate.
bool AllFinite(const CalibrationResult& r) {
  auto finite = [](const std::optional<double>& v) { return !v || std::isfinite(*v); };
  bool ok = r.base_from_sensor.translation.allFinite() &&
            r.base_from_sensor.rotation.coeffs().allFinite() && r.covariance.allFinite() &&
            std::isfinite(r.residuals.rms) && std::isfinite(r.residuals.max);
  for (int i = 0; i < 3; ++i)
    ok = ok && finite(r.sensor_p_sigma[i]) && finite(r.sensor_rot_sigma_deg[i]);
  for (const ToolResult& t : r.tools) {
    ok = ok && t.offset.allFinite() && finite(t.radius) && finite(t.radius_sigma);
    for (const auto& s : t.sigma) ok = ok && finite(s);
  }
  return ok;
}

// An algebraic estimate (`result`, at `x`) checked and reported as the joint
// estimate checks and reports its own: observability from the data's
// geometry, the residuals per observation, the fit against the session's
// noise (exit 4 naming the likely cause), weak directions and warnings.
StatusOr<CalibrationResult> FinishAlgebraic(const Session& session, const CalibrationParameters& x,
                                            const EstimateOptions& estimate_options,
                                            CalibrationResult result) {
  const JointEstimatorOptions& options = estimate_options.joint;
  const ProblemOptions problem_options = ProblemOptions::WithNoiseOf(session);
  // Ceres refuses (aborts on) a parameter block that is not finite.
  if (!x.AllFinite())
    return Status::NotConverged("the " + result.method +
                                " estimate is not finite (the data overflow the arithmetic)");
  CalibrationProblem problem(session, x, problem_options);
  const StatusOr<Observability> observability =
      AnalyzeObservability(problem, session, options.observability);
  if (!observability.ok()) return observability.status().WithPrefix(result.method);
  if (!observability->complete() && !options.allow_partial) {
    std::string words;
    for (const auto& w : observability->unobservable) words += (words.empty() ? "" : "; ") + w;
    return Status::Unobservable("the data cannot determine every unknown: " + words);
  }
  result.rank = observability->rank;
  result.unobservable = observability->unobservable;
  result.determined = observability->determined;
  result.residuals = SummarizeResiduals(problem);
  result.per_observation = ObservationResiduals(session, x, problem_options, {});
  if (SessionGivesNoise(session, problem_options.measurements)) {
    const double rms_sigma = WhitenedRms(&problem, observability->rank);
    if (rms_sigma > estimate_options.max_algebraic_whitened_rms)
      return MisfitStatus(result.method, session, x, problem_options, options.solver, rms_sigma,
                          options.max_whitened_rms);
  }
  // Weak directions from the covariance the data would give at this estimate
  // (not reported: an algebraic estimate is not its minimum).
  for (std::string& w : WeakDirectionsAt(&problem, *observability, session, options.observability))
    result.warnings.push_back(std::move(w));
  if (options.loss != LossType::kNone)
    result.warnings.push_back("the " + result.method +
                              " method has no robust loss: outliers are not tested (the loss "
                              "applies to the joint methods)");
  AddSessionWarnings(session, problem_options.measurements, result.residuals.rms, &result);
  result.notes.emplace_back("covariance", "none: an algebraic estimate (use method joint for one)");
  if (!result.truth_error) AddTruthError(session, &result);
  return result;
}

// The algebraic initializer's estimate as a result.
StatusOr<CalibrationResult> LinearResult(const Session& session,
                                         const EstimateOptions& estimate_options) {
  const JointEstimatorOptions& options = estimate_options.joint;
  const auto start = std::chrono::steady_clock::now();
  JointEstimatorOptions linear = options;
  linear.initialization = Initialization::kLinear;
  std::string how;
  StatusOr<CalibrationParameters> estimate = InitialEstimate(session, linear, &how);
  if (!estimate.ok()) return estimate.status();
  if (!estimate->AllFinite()) return Status::NotConverged("the linear estimate is not finite");
  CalibrationResult result;
  result.method = "linear";
  result.base_from_sensor = estimate->base_from_sensor;
  for (size_t k = 0; k < session.tools.size(); ++k) {
    ToolResult t;
    t.name = session.tools[k].name;
    t.offset = estimate->tcp_in_flange[k];
    t.reference = session.tools[k].offset.has_value();
    result.tools.push_back(t);
  }
  result.termination = "ALGEBRAIC";
  StatusOr<CalibrationResult> finished =
      FinishAlgebraic(session, *estimate, estimate_options, std::move(result));
  if (finished.ok())
    finished->time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return finished;
}

StatusOr<CalibrationResult> EstimateWith(const Session& session, const EstimateOptions& options,
                                         ClosedFormStages* stages) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  switch (options.method) {
    case Method::kJoint:
    case Method::kJointEdges: {
      JointEstimatorOptions joint = options.joint;
      joint.measurements =
          options.method == Method::kJoint ? MeasurementKind::kPoints : MeasurementKind::kEdges;
      if (options.estimate_robot_noise) return EstimateJointWithNoiseComponents(session, joint);
      return EstimateJoint(session, joint);
    }
    case Method::kClosedForm:
    case Method::kClosedFormHyper: {
      StatusOr<ClosedFormOptions> cf = ClosedFormOptionsForMethod(MethodName(options.method));
      if (!cf.ok()) return cf.status();
      StatusOr<CalibrationResult> result = EstimateClosedForm(session, *cf, stages);
      // The paper's stages need its motions; --allow-partial cannot stand in
      // for a missing stage, but the other methods take any motions.
      if (result.status().code() == StatusCode::kUnobservable)
        return Status::Unobservable(result.status().message() +
                                    " (the closed forms need the paper's sequence of motions; "
                                    "methods joint and linear take any)");
      if (!result.ok()) return result.status();
      const CalibrationParameters x = ParametersFrom(session, *result);
      return FinishAlgebraic(session, x, options, std::move(*result));
    }
    case Method::kLinear:
      return LinearResult(session, options);
    case Method::kClassic: {
      StatusOr<CalibrationResult> result = EstimateFixedBeamClassic(session);
      if (!result.ok()) return result.status();
      const CalibrationParameters x = ParametersFrom(session, *result);
      return FinishAlgebraic(session, x, options, std::move(*result));
    }
  }
  return Status::InvalidInput("unknown method");
}

}  // namespace

std::vector<std::string> WeakDirectionsAt(CalibrationProblem* problem,
                                          const Observability& observability,
                                          const Session& session,
                                          const ObservabilityOptions& options) {
  const StatusOr<Eigen::MatrixXd> information = problem->Information(nullptr);
  if (!information.ok()) return {};
  const StatusOr<Eigen::MatrixXd> covariance =
      ParameterCovariance(*problem, *information, observability);
  if (!covariance.ok()) return {};
  return WeakDirections(*covariance, observability, *problem, session, options);
}

StatusOr<CalibrationResult> Estimate(const Session& session, const EstimateOptions& options,
                                     ClosedFormStages* stages) {
  StatusOr<CalibrationResult> result = EstimateWith(session, options, stages);
  if (result.ok() && !AllFinite(*result))
    return Status::NotConverged(
        std::string(MethodName(options.method)) +
        ": the estimate is not a finite number (the data overflow the arithmetic)");
  return result;
}

}  // namespace beamcal
