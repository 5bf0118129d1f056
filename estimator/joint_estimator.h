// The joint estimate: R_S^B, p_S^B and every unknown tool offset refined
// together from all measurements with Ceres (DESIGN.md, "Joint estimate").
#ifndef BEAMCAL_ESTIMATOR_JOINT_ESTIMATOR_H_
#define BEAMCAL_ESTIMATOR_JOINT_ESTIMATOR_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "ceres/ceres.h"
#include "core/session.h"
#include "core/status.h"
#include "estimator/calibration_problem.h"
#include "estimator/linear_initializer.h"
#include "estimator/observability.h"

namespace beamcal {

enum class Initialization {
  kAuto,        // The closed form where the session has the paper's motions, else linear.
  kClosedForm,  // The paper's stages only (fails without their motions).
  kLinear,      // The algebraic solution only.
  kGiven,       // JointEstimatorOptions::initial.
};

struct JointEstimatorOptions {
  // Which measurement each observation contributes: the located TCP
  // ("joint") or the raw edges ("joint-edges"); each falls back to the other
  // where an observation lacks it.
  MeasurementKind measurements = MeasurementKind::kPoints;
  // Robust loss used to find outliers; the final estimate and covariance are
  // plain least squares on the inliers (robust weights would bias the
  // covariance).
  LossType loss = LossType::kHuber;
  // Loss scale in units of sigma.
  double loss_scale = 2.0;
  // A residual block is an outlier when its whitened squared norm exceeds
  // the chi-square quantile (of its size: 3 for a point, 1 for an edge) at
  // 1 - outlier_probability.
  double outlier_probability = 1e-3;
  // More outlying observations than this fraction: the session is refused
  // (kNotConverged) rather than answered wrongly.
  double max_outlier_fraction = 1.0 / 3.0;
  // With a known noise level, a converged solution whose whitened residual
  // RMS exceeds this does not fit the data (a wrong local minimum): refused.
  double max_whitened_rms = 3.0;
  // With a known noise level, a fit whose chi-square (the whitened squared
  // residuals of the inliers, over their dof) has a survival below this is
  // refused too: the declared noise cannot explain the residuals (robot pose
  // noise left out, usually), and the covariance would be overconfident. A
  // right model is refused once in 1 / misfit_probability sessions.
  double misfit_probability = 1e-6;
  // Estimate each unknown tool's ball radius from the edges.
  bool estimate_radius = false;
  // Estimate the signal latency of latched edges (needs their flange
  // velocities), starting from the session's latency_ms.
  bool estimate_latency = false;
  // Undetermined directions: false gives kUnobservable (exit 3); true
  // estimates the rest and reports them (null sigma).
  bool allow_partial = false;
  Initialization initialization = Initialization::kAuto;
  std::optional<CalibrationParameters> initial;  // For kGiven.
  ObservabilityOptions observability;
  LinearInitializerOptions linear;
  // Levenberg-Marquardt with dense QR (normal Cholesky past 30,000 residuals,
  // SolveRewhitened: docs/BENCHMARKS.md, issue 16); tolerances tight enough
  // for 1e-6 mm recovery from noise-free data.
  ceres::Solver::Options solver;

  JointEstimatorOptions();
  // OK, or InvalidInput naming the first field out of its bounds and the
  // bound (as ceres::Solver::Options::IsValid).
  Status Check() const;
};

// Everything the estimate found, beyond the result file.
struct JointEstimate {
  CalibrationParameters initial;
  std::string initialization;  // "closed-form", "linear" or "given".
  CalibrationParameters parameters;
  std::vector<std::string> labels;  // Of `covariance`.
  Eigen::MatrixXd covariance;       // mm and rad (full rotation angles in {B}).
  Observability observability;
  // 1/2 |r|^2 of each observation's whitened residuals in the final fit (0
  // for observations not used).
  std::vector<double> cost_per_observation;
  std::vector<int> outliers;  // Observation indices.
  // The blocks left out as outliers: per observation, the point and each
  // edge (ProblemOptions::drop_point, drop_edge).
  std::vector<bool> drop_point;
  std::vector<std::vector<bool>> drop_edge;
  bool sigma_known = true;
  // A-posteriori variance factor s0^2 = 2 cost / (m - n); the covariance is
  // scaled by it when the session gives no sigma.
  double variance_factor = 1.0;
  Eigen::Vector3d sigma_tcp = Eigen::Vector3d::Zero();  // As used, mm.
  double sigma_edge = 0.0;
  ceres::Solver::Summary summary;  // Of the final solve.
  int iterations = 0;              // Over all solves.
};

// Fails with options.Check()'s status on invalid options.
StatusOr<CalibrationResult> EstimateJoint(const Session& session,
                                          const JointEstimatorOptions& options,
                                          JointEstimate* details = nullptr);

// The initial estimate the joint estimate starts from, on its own
// (`beamcal estimate --method=linear` reports Initialization::kLinear).
StatusOr<CalibrationParameters> InitialEstimate(const Session& session,
                                                const JointEstimatorOptions& options,
                                                std::string* method);

// The located TCPs for initialization: tcp_S, or fitted to the edges.
std::vector<std::optional<Eigen::Vector3d>> InitializationPoints(const Session& session);

// Count, RMS and largest magnitude (mm) of the residual components of the
// active measurement blocks of `problem` at its values.
ResidualSummary SummarizeResiduals(const CalibrationProblem& problem);
// The same from its BlockErrorsMm(), evaluated once for the caller's other
// uses.
ResidualSummary SummarizeResiduals(const CalibrationProblem& problem, const BlockVectors& errors);

// Chi-square quantile for 1 or 3 degrees of freedom.
double ChiSquareQuantile(int dof, double probability);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_JOINT_ESTIMATOR_H_
