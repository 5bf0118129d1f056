#include "estimator/fit_report.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "core/text.h"
#include "estimator/joint_estimator_stages.h"

namespace beamcal {
namespace {

// `options` without drops, loss or gauge prior: every measurement, plainly.
ProblemOptions Plain(const ProblemOptions& options) {
  ProblemOptions plain = options;
  plain.loss = LossType::kNone;
  plain.drop_point.clear();
  plain.drop_edge.clear();
  plain.tangent_prior_directions.resize(0, 0);
  plain.tangent_prior_anchor.reset();
  return plain;
}

struct Refit {
  CalibrationParameters parameters;
  double rms_sigma = 0.0;
};

// A plain least-squares fit of `session` from `start`; nullopt if it fails.
std::optional<Refit> FitAgain(const Session& session, const CalibrationParameters& start,
                              const ProblemOptions& options, const ceres::Solver::Options& solver) {
  ProblemOptions plain = options;
  plain.loss = LossType::kNone;
  plain.tangent_prior_directions.resize(0, 0);
  plain.tangent_prior_anchor.reset();
  CalibrationProblem problem(session, start, plain);
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem.problem(), &summary);
  if (summary.termination_type == ceres::FAILURE) return std::nullopt;
  Refit fit;
  fit.parameters = problem.Parameters();
  if (!fit.parameters.AllFinite()) return std::nullopt;
  fit.rms_sigma = WhitenedRms(&problem, problem.num_tangent());
  return fit;
}

bool HasObservations(const Session& session, const std::string& tool) {
  return std::any_of(session.observations.begin(), session.observations.end(),
                     [&](const Observation& o) { return o.tool == tool; });
}

}  // namespace

std::vector<ObservationResidual> ObservationResiduals(const Session& session,
                                                      const CalibrationParameters& parameters,
                                                      const ProblemOptions& options,
                                                      const std::vector<int>& outliers) {
  CalibrationProblem problem(session, parameters, Plain(options));
  // The robot's errors (where they are unknowns) fitted at these values. A
  // fit that fails leaves them at its last accepted step: the residuals are
  // then a little larger, never smaller, than at the fitted errors.
  static_cast<void>(problem.FitRobotShifts());
  return ObservationResiduals(session, parameters, problem, problem.BlockResiduals(),
                              problem.BlockErrorsMm(), outliers);
}

std::vector<ObservationResidual> ObservationResiduals(const Session& session,
                                                      const CalibrationParameters& parameters,
                                                      const CalibrationProblem& problem,
                                                      const BlockVectors& residuals,
                                                      const BlockVectors& errors,
                                                      const std::vector<int>& outliers) {
  std::vector<ObservationResidual> out(session.observations.size());
  std::vector<double> squared(session.observations.size(), 0.0);
  for (size_t b = 0; b < problem.blocks().size(); ++b) {
    const CalibrationProblem::Block& block = problem.blocks()[b];
    if (block.prior) continue;
    squared[block.observation] += residuals[b].squaredNorm();
    if (block.edge >= 0) out[block.observation].edges_mm.push_back(errors[b](0));
  }
  const Pose sensor_from_base = parameters.base_from_sensor.Inverse();
  for (size_t i = 0; i < out.size(); ++i) {
    const Observation& o = session.observations[i];
    out[i].id = o.id;
    out[i].whitened = std::sqrt(squared[i]);
    if (o.tcp_in_sensor) {
      const int k = static_cast<int>(session.FindTool(o.tool) - session.tools.data());
      out[i].tcp_mm =
          *o.tcp_in_sensor - sensor_from_base * (o.base_from_flange * parameters.tcp_in_flange[k]);
    }
  }
  for (int i : outliers) out[i].outlier = true;
  return out;
}

bool SessionGivesNoise(const Session& session, MeasurementKind measurements) {
  const std::vector<bool> edges = UsesEdges(session, measurements);
  const bool any_edges = std::find(edges.begin(), edges.end(), true) != edges.end();
  const bool any_points = std::find(edges.begin(), edges.end(), false) != edges.end();
  return (!any_points || session.sensor.TcpSigma()) && (!any_edges || session.sensor.sigma_edge);
}

double WhitenedRms(CalibrationProblem* problem, int num_parameters) {
  const BlockVectors residuals = problem->BlockResiduals();
  double sum = problem->RobotShiftSquaredNorm();
  int count = 0;
  for (size_t b = 0; b < residuals.size(); ++b) {
    sum += residuals[b].squaredNorm();
    count += static_cast<int>(residuals[b].size());
  }
  return std::sqrt(sum / std::max(1, count - num_parameters));
}

namespace {

// Robot pose noise the session leaves out (or declares too small) is the
// usual cause of residuals wider than the sensor's noise. Its size per axis
// at the TCP: the located TCPs' mean squared residual per coordinate (over
// its dof) less the sensor's mean variance, e^2; else, without located TCPs,
// sigma^2 (rms^2 - 1). That is a robot position noise sigma_p = e, or a
// rotation noise acting across the tool's arm |t| on two of the three axes,
// sigma_rot^2 |t|^2 2/3 = e^2 per axis on average.
std::string RobotNoiseAdvice(const Session& session, const CalibrationParameters& parameters,
                             double sigma_mm, double rms_sigma) {
  double excess_sq = sigma_mm * sigma_mm * (rms_sigma * rms_sigma - 1.0);
  const std::optional<Eigen::Vector3d> sigma_tcp = session.sensor.TcpSigma();
  const Pose sensor_from_base = parameters.base_from_sensor.Inverse();
  double sum_sq = 0.0;
  int count = 0;
  for (const Observation& o : session.observations) {
    const Tool* tool = session.FindTool(o.tool);
    if (!o.tcp_in_sensor || tool == nullptr) continue;
    const int k = static_cast<int>(tool - session.tools.data());
    sum_sq +=
        (*o.tcp_in_sensor - sensor_from_base * (o.base_from_flange * parameters.tcp_in_flange[k]))
            .squaredNorm();
    count += 3;
  }
  int unknowns = 6;
  for (const Tool& t : session.tools) unknowns += t.offset ? 0 : 3;
  if (sigma_tcp && count > unknowns)
    excess_sq = sum_sq / (count - unknowns) - sigma_tcp->squaredNorm() / 3.0;
  const double excess = std::sqrt(std::max(0.0, excess_sq));
  double arm = 0.0;
  for (const Eigen::Vector3d& t : parameters.tcp_in_flange) arm = std::max(arm, t.norm());
  std::string advice = RobotNoiseCause(excess, arm);
  if (session.robot)
    advice += " (the session declares robot.sigma_p " +
              FormatNumber("%.3g", session.robot->sigma_p) + " mm, robot.sigma_rot_deg " +
              FormatNumber("%.3g", session.robot->sigma_rot_deg) + " deg)";
  return advice +
         ": declare what the robot's data sheet or a repeatability test gives, as \"robot\": " +
         "{\"sigma_p\": mm, \"sigma_rot_deg\": deg} (docs/FORMAT_NOTES.md)";
}

}  // namespace

std::string RobotNoiseCause(double excess_mm, double arm_mm) {
  std::string cause = "robot pose noise is the usual cause: " + FormatNumber("%.2g", excess_mm) +
                      " mm per axis at the TCP beyond the sensor's is a robot repeatability of "
                      "robot.sigma_p " +
                      FormatNumber("%.2g", excess_mm) + " mm";
  // Rotation noise acts across the arm only: 2 of 3 axes, sigma_rot |a|.
  if (arm_mm > 0.0)
    cause += " or robot.sigma_rot_deg " +
             FormatNumber("%.2g", excess_mm / (arm_mm * std::sqrt(2.0 / 3.0)) * kRadToDeg) +
             " deg on this " + FormatNumber("%.0f", arm_mm) + " mm tool";
  return cause;
}

Status MisfitStatus(const std::string& what, const Session& session,
                    const CalibrationParameters& parameters, const ProblemOptions& options,
                    const ceres::Solver::Options& solver, double rms_sigma, double max_rms_sigma) {
  const std::string misfit = what + ": the solution does not fit the data: residual RMS is " +
                             FormatNumber("%.3g", rms_sigma) + " sigma";
  // The estimate itself: the same data fit from it (an algebraic method's
  // answer can be off where the data are fine).
  if (const auto fit = FitAgain(session, parameters, options, solver);
      fit && fit->rms_sigma <= max_rms_sigma)
    return Status::NotConverged(misfit + ": the estimate is off, not the data (a least-squares " +
                                "fit of the same data from it leaves " +
                                FormatNumber("%.3g", fit->rms_sigma) + " sigma): use method joint");
  // A prior the measurements alone put elsewhere.
  if (const auto& prior = session.priors.sensor_height) {
    Session without = session;
    without.priors.sensor_height.reset();
    if (const auto fit = FitAgain(without, parameters, options, solver);
        fit && fit->rms_sigma <= max_rms_sigma) {
      const double z = fit->parameters.base_from_sensor.translation.z();
      return Status::NotConverged(
          misfit +
          ": the sensor_height prior does not fit (the measurements alone put the sensor " +
          "at z = " + FormatNumber("%.3f", z) + " mm, " + FormatNumber("%.3f", z - prior->value) +
          " mm or " + FormatNumber("%.1f", std::abs(z - prior->value) / prior->sigma) +
          " sigma from the prior's " + FormatNumber("%.3f", prior->value) +
          " mm): check priors.sensor_height");
    }
  }
  // A reference tool whose given offset the rest of the data contradict.
  for (size_t k = 0; k < session.tools.size(); ++k) {
    const Tool& tool = session.tools[k];
    if (!tool.offset || !HasObservations(session, tool.name)) continue;
    Session freed = session;
    freed.tools[k].offset.reset();
    if (const auto fit = FitAgain(freed, parameters, options, solver);
        fit && fit->rms_sigma <= max_rms_sigma) {
      const Eigen::Vector3d& found = fit->parameters.tcp_in_flange[k];
      return Status::NotConverged(
          misfit + ": the reference tool " + tool.name +
          " does not fit (the data put its offset at " + FormatPoint(found) + " mm in {F}, " +
          FormatNumber("%.3f", (found - *tool.offset).norm()) + " mm from the given " +
          FormatPoint(*tool.offset) + "): check tools." + tool.name + ".offset");
    }
  }
  // Latched edges that come late: a signal latency the model leaves out
  // (1-5 ms at 50-250 mm/s is 0.05-1.25 mm along the path).
  if (!options.estimate_latency && HasLatchedVelocities(session)) {
    ProblemOptions with_latency = options;
    with_latency.estimate_latency = true;
    if (const auto fit = FitAgain(session, parameters, with_latency, solver);
        fit && fit->rms_sigma <= max_rms_sigma)
      return Status::NotConverged(
          misfit + ": the latched edges come late: with a signal latency of " +
          FormatNumber("%.3g", fit->parameters.latency_ms) + " ms they fit (" +
          FormatNumber("%.3g", fit->rms_sigma) + " sigma), where the session " +
          (session.sensor.latency_ms
               ? "declares sensor.latency_ms " + FormatNumber("%.3g", *session.sensor.latency_ms)
               : std::string("declares none")) +
          ": estimate it (estimate --estimate-latency, method joint) or declare it as "
          "sensor.latency_ms");
  }
  // Otherwise: the noise the residuals imply against the declared one.
  const std::vector<bool> edges = UsesEdges(session, options.measurements);
  std::vector<std::string> levels;
  auto level = [&](const char* name, double sigma) {
    levels.push_back("about " + FormatNumber("%.3g", sigma * rms_sigma) +
                     " mm where the session declares " + name + " " + FormatNumber("%.3g", sigma) +
                     " mm");
  };
  const auto tcp_sigma = session.sensor.TcpSigma();
  if (tcp_sigma && std::find(edges.begin(), edges.end(), false) != edges.end())
    level("sigma_tcp", tcp_sigma->maxCoeff());
  if (session.sensor.sigma_edge && std::find(edges.begin(), edges.end(), true) != edges.end())
    level("sigma_edge", *session.sensor.sigma_edge);
  std::string implied;
  for (size_t i = 0; i < levels.size(); ++i) implied += (i ? ", and " : "") + levels[i];
  const double declared =
      tcp_sigma ? tcp_sigma->maxCoeff() : session.sensor.sigma_edge.value_or(0.0);
  return Status::NotConverged(
      misfit + ": the residuals imply noise of " + implied + "; " +
      RobotNoiseAdvice(session, parameters, declared, rms_sigma) +
      "; if it is the sensor's noise, declare that; otherwise the solution is a wrong local "
      "minimum or the data hold a mistake (units, conventions, a moved sensor or tool)");
}

void AddSessionWarnings(const Session& session, MeasurementKind measurements,
                        double residual_rms_mm, CalibrationResult* result) {
  for (const std::string& w : session.warnings) result->warnings.push_back(w);
  for (const Tool& tool : session.tools)
    if (!HasObservations(session, tool.name))
      result->warnings.push_back("tool " + tool.name +
                                 " is declared but has no observations: it is not estimated");
  if (!SessionGivesNoise(session, measurements))
    result->warnings.push_back(
        "the session gives no noise level (sensor.sigma_tcp, sensor.sigma_edge): estimated from "
        "the residuals as " +
        FormatNumber("%.3g", residual_rms_mm) + " mm, so the fit cannot be checked against it");
  // One variance factor scales all the noise then, the robot's with the
  // sensor's: the robot's declared share is not used (issue 17).
  if (!SessionGivesNoise(session, measurements) && session.HasRobotNoise())
    result->warnings.push_back(
        "the session declares the robot's pose noise (robot) but not the sensor's: the declared "
        "robot noise is not used, and one noise level estimated from the residuals stands for "
        "both; declare the sensor's noise too for the robot's to count");
}

}  // namespace beamcal
