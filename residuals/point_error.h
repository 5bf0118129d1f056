// Residual of one located TCP.
#ifndef BEAMCAL_RESIDUALS_POINT_ERROR_H_
#define BEAMCAL_RESIDUALS_POINT_ERROR_H_

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "ceres/sized_cost_function.h"

namespace beamcal {

// The located TCP m = tcp_S is the tool offset t carried through the flange
// and the sensor poses (FORMAT.md's measurement model):
//
//   m = R^T (R_F t + p_F - p) + noise,    R = R_S^B, p = p_S^B,
//
// with (R_F, p_F) = H_F^B known from the robot. The residual is the
// difference whitened by a square-root information W (W^T W = C^-1 for the
// located TCP's covariance C):
//
//   r = W (R^T (R_F t + p_F - p) - m).
//
// for the sensor's noise C = diag(sigma^2), W = diag(1 / sigma). (Robot pose
// noise, shared by the located TCPs of one stay of the robot, is whitened on
// top of this: CorrelatedRowsCost, estimator/calibration_problem.cc.)
//
// Parameters: sensor rotation as an Eigen quaternion (x, y, z, w; used with
// ceres::EigenQuaternionManifold), sensor position p, tool offset t.
//
// Jacobians (Evaluate; operator() is the autodiff reference the tests
// compare them with): with y = R_F t + p_F - p and c = R^T y,
//
//   dr/dq = W dc/dq (ConjugateRotation),  dr/dp = -W R^T,  dr/dt = W R^T R_F.
class TcpPointError final : public ceres::SizedCostFunction<3, 4, 3, 3> {
 public:
  TcpPointError(const Eigen::Quaterniond& flange_rotation, const Eigen::Vector3d& flange_position,
                const Eigen::Vector3d& tcp_in_sensor, const Eigen::Vector3d& sigma)
      : flange_rotation_(flange_rotation.toRotationMatrix()),
        flange_position_(flange_position),
        tcp_in_sensor_(tcp_in_sensor),
        sqrt_information_(sigma.cwiseInverse().asDiagonal()) {}

  template <typename T>
  bool operator()(const T* const sensor_rotation_ptr, const T* const sensor_position_ptr,
                  const T* const tcp_in_flange_ptr, T* residuals_ptr) const {
    Eigen::Map<const Eigen::Quaternion<T>> sensor_rotation(sensor_rotation_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> sensor_position(sensor_position_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> tcp_in_flange(tcp_in_flange_ptr);

    // Known quantities stay double: mixed products do not carry derivatives
    // of constants.
    const Eigen::Matrix<T, 3, 1> tcp_in_base = flange_rotation_ * tcp_in_flange + flange_position_;
    const Eigen::Matrix<T, 3, 1> predicted =
        sensor_rotation.conjugate() * (tcp_in_base - sensor_position);

    Eigen::Map<Eigen::Matrix<T, 3, 1>> residuals(residuals_ptr);
    residuals = sqrt_information_ * (predicted - tcp_in_sensor_);
    return true;
  }

  bool Evaluate(const double* const* parameters, double* residuals,
                double** jacobians) const override;

  // The analytic cost function, and the autodiff one (the reference).
  static ceres::CostFunction* Create(const Eigen::Quaterniond& flange_rotation,
                                     const Eigen::Vector3d& flange_position,
                                     const Eigen::Vector3d& tcp_in_sensor,
                                     const Eigen::Vector3d& sigma);
  static ceres::CostFunction* CreateAutoDiff(const Eigen::Quaterniond& flange_rotation,
                                             const Eigen::Vector3d& flange_position,
                                             const Eigen::Vector3d& tcp_in_sensor,
                                             const Eigen::Vector3d& sigma);
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW

 private:
  const Eigen::Matrix3d flange_rotation_;
  const Eigen::Vector3d flange_position_;
  const Eigen::Vector3d tcp_in_sensor_;
  const Eigen::Matrix3d sqrt_information_;
};

}  // namespace beamcal

#endif  // BEAMCAL_RESIDUALS_POINT_ERROR_H_
