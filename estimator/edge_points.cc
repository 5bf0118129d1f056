#include "estimator/edge_points.h"

#include <Eigen/Eigenvalues>

#include "ceres/ceres.h"
#include "estimator/calibration_problem.h"
#include "residuals/edge_error.h"

namespace beamcal {

std::optional<Eigen::Vector3d> FitTcpToEdges(const Observation& observation,
                                             const SensorSpec& sensor, double radius) {
  const double half_width = 0.5 * sensor.beam_width;
  if (observation.edges.size() < 3 || radius + half_width <= 0.0) return std::nullopt;
  // Edges latched while the robot moved have no one flange pose to locate
  // the TCP at.
  for (const Edge& e : observation.edges)
    if (e.base_from_flange) return std::nullopt;

  // With identity sensor and flange poses the "tool offset" of BeamEdgeError
  // is the TCP in {S} itself.
  double rotation[4] = {0.0, 0.0, 0.0, 1.0};
  double position[3] = {0.0, 0.0, 0.0};
  double radius_block = radius;
  // Start above the middle of the edges: scans run below the ball's centre.
  Eigen::Vector3d tcp = Eigen::Vector3d::Zero();
  for (const Edge& e : observation.edges) tcp += e.axes.Position();
  tcp /= static_cast<double>(observation.edges.size());
  tcp.z() += radius + half_width;

  ceres::Problem::Options problem_options;
  ceres::Problem problem(problem_options);
  for (const Edge& e : observation.edges) {
    problem.AddResidualBlock(
        BeamEdgeError::Create(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(), e.axes,
                              sensor.Beam(e.beam), half_width, e.scan, 1.0),
        nullptr, rotation, position, tcp.data(), &radius_block);
  }
  problem.SetParameterBlockConstant(rotation);
  problem.SetParameterBlockConstant(position);
  problem.SetParameterBlockConstant(&radius_block);

  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 50;
  options.function_tolerance = 1e-14;
  options.parameter_tolerance = 1e-14;
  options.gradient_tolerance = 1e-16;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (summary.termination_type != ceres::CONVERGENCE) return std::nullopt;

  // The three coordinates must be fixed by the edges: a well-conditioned
  // normal matrix.
  ceres::Problem::EvaluateOptions eval;
  eval.parameter_blocks = {tcp.data()};
  ceres::CRSMatrix jacobian;
  problem.Evaluate(eval, nullptr, nullptr, nullptr, &jacobian);
  const Eigen::Matrix3d info = InformationFromJacobian(jacobian);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(info, Eigen::EigenvaluesOnly);
  if (!(eig.eigenvalues()(0) > 1e-8 * eig.eigenvalues()(2))) return std::nullopt;
  if (!tcp.allFinite()) return std::nullopt;
  return tcp;
}

}  // namespace beamcal
