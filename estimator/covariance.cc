#include "estimator/covariance.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>

#include "glog/logging.h"

namespace beamcal {
StatusOr<Eigen::MatrixXd> ParameterCovariance(CalibrationProblem& problem,
                                              const Eigen::MatrixXd& information,
                                              const Observability& observability) {
  const int n = problem.num_tangent();
  CHECK_EQ(information.rows(), n);
  const ParameterLayout layout = problem.layout();
  // In the metric where the observability analysis drew the line (rotations
  // as mm at kLeverArmMm), where the information is well scaled. Over the
  // determined subspace only: B, the orthonormal complement of the geometric
  // null space in that metric, in which the gauge of a partial estimate holds
  // the null directions fixed: covariance = B (B^T I B)^-1 B^T. Undetermined
  // directions get no variance.
  const Eigen::VectorXd metric = layout.TangentToMetric();
  const Eigen::MatrixXd info_metric =
      metric.cwiseInverse().asDiagonal() * information * metric.cwiseInverse().asDiagonal();
  const Eigen::MatrixXd null_metric = metric.asDiagonal() * observability.null_space;
  Eigen::MatrixXd basis = Eigen::MatrixXd::Identity(n, n);
  if (null_metric.cols() > 0) {
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(null_metric, Eigen::ComputeFullU);
    basis = svd.matrixU().rightCols(n - null_metric.cols());
  }
  const Eigen::MatrixXd reduced = basis.transpose() * info_metric * basis;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (reduced + reduced.transpose()));
  if (eig.info() != Eigen::Success ||
      !(eig.eigenvalues().size() == 0 || eig.eigenvalues().minCoeff() > 0.0))
    return Status::NotConverged(
        "the covariance could not be computed (information matrix is singular on the determined "
        "directions)");
  const Eigen::MatrixXd cov_metric = basis * eig.eigenvectors() *
                                     eig.eigenvalues().cwiseInverse().asDiagonal() *
                                     eig.eigenvectors().transpose() * basis.transpose();
  // Back from the metric to tangent coordinates, then to full angles.
  const Eigen::VectorXd scale = layout.TangentToPhysical().cwiseProduct(metric.cwiseInverse());
  return Eigen::MatrixXd(scale.asDiagonal() * cov_metric * scale.asDiagonal());
}

double CramerRaoBound::ToolRmse(const std::string& tool) const {
  for (size_t i = 0; i < labels.size(); ++i)
    if (labels[i] == tool + ".x") return std::sqrt(covariance.block<3, 3>(i, i).trace());
  return std::nan("");
}

Eigen::Matrix3d CramerRaoBound::ToolCovariance(const std::string& tool) const {
  for (size_t i = 0; i < labels.size(); ++i)
    if (labels[i] == tool + ".x") return covariance.block<3, 3>(i, i);
  return Eigen::Matrix3d::Zero();
}

StatusOr<CramerRaoBound> ComputeCramerRaoBound(const Session& session,
                                               const CalibrationParameters& truth,
                                               const ProblemOptions& problem_options) {
  ProblemOptions options = problem_options;
  options.loss = LossType::kNone;
  CalibrationProblem problem(session, truth, options);
  const StatusOr<Eigen::MatrixXd> information = problem.Information(nullptr);
  if (!information.ok()) return information.status();
  StatusOr<Observability> observability = AnalyzeObservability(problem, session);
  if (!observability.ok()) return observability.status();
  CramerRaoBound bound;
  bound.labels = problem.labels();
  bound.observability = std::move(*observability);
  StatusOr<Eigen::MatrixXd> covariance =
      ParameterCovariance(problem, *information, bound.observability);
  if (!covariance.ok()) return covariance.status();
  bound.covariance = *covariance;
  return bound;
}

}  // namespace beamcal
