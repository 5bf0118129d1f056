#include "residuals/robot_shift.h"

#include <vector>

namespace beamcal {

RobotShiftedCost::RobotShiftedCost(const ceres::CostFunction* measurement,
                                   const Eigen::Matrix3d* sqrt_covariance)
    : measurement_(measurement), sqrt_covariance_(sqrt_covariance) {
  set_num_residuals(measurement->num_residuals());
  *mutable_parameter_block_sizes() = measurement->parameter_block_sizes();
  mutable_parameter_block_sizes()->push_back(3);
}

bool RobotShiftedCost::Evaluate(const double* const* parameters, double* residuals,
                                double** jacobians) const {
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const int n = static_cast<int>(measurement_->parameter_block_sizes().size());
  const int d = num_residuals();
  const Eigen::Map<const Eigen::Vector3d> u(parameters[n]);
  const Eigen::Vector3d shifted =
      Eigen::Map<const Eigen::Vector3d>(parameters[1]) - *sqrt_covariance_ * u;
  std::vector<const double*> at(parameters, parameters + n);
  at[1] = shifted.data();
  if (!jacobians) return measurement_->Evaluate(at.data(), residuals, nullptr);
  // The sensor position's Jacobian is needed for u's even where p is held.
  RowMajor d_position(d, 3);
  std::vector<double*> measurement_jacobians(jacobians, jacobians + n);
  if (jacobians[n] && !jacobians[1]) measurement_jacobians[1] = d_position.data();
  if (!measurement_->Evaluate(at.data(), residuals, measurement_jacobians.data())) return false;
  if (jacobians[n]) {
    const Eigen::Map<const RowMajor> dp(measurement_jacobians[1], d, 3);
    Eigen::Map<RowMajor>(jacobians[n], d, 3) = -dp * *sqrt_covariance_;
  }
  return true;
}

bool RobotShiftPrior::Evaluate(const double* const* parameters, double* residuals,
                               double** jacobians) const {
  Eigen::Map<Eigen::Vector3d>{residuals} = Eigen::Map<const Eigen::Vector3d>(parameters[0]);
  if (jacobians && jacobians[0])
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(jacobians[0]).setIdentity();
  return true;
}

}  // namespace beamcal
