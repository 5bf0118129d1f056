// A measurement whose flange was displaced by the robot's pose error, the
// error an unknown of its own.
#ifndef BEAMCAL_RESIDUALS_ROBOT_SHIFT_H_
#define BEAMCAL_RESIDUALS_ROBOT_SHIFT_H_

#include <Eigen/Core>

#include "ceres/cost_function.h"
#include "ceres/sized_cost_function.h"

namespace beamcal {

// Edges respond to the TCP's position nonlinearly where a beam grazes the
// tool (a chord near the ball's rim: the paper's locates scan 0.05-0.1 mm
// from it), so the robot's error cannot be carried to them to first order:
// at 0.02 mm and 0.005 deg the linearized covariance was too small by tens
// of times on some sessions. Instead the error is an unknown of the stay it
// belongs to, with its prior, and every measurement of the stay is
// evaluated exactly at the displaced flange: the joint maximum a posteriori
// of the calibration and the errors, whose information for the calibration
// (the Schur complement over the errors) is the marginal one.
//
// The error is the TCP's displacement delta in {B}, delta = L u, u ~ N(0, I)
// (RobotShiftPrior), L L^T the robot's covariance of the TCP
// (RobotNoiseCovariance in {B}). It moves the TCP, not the tool's axis: the
// tilt the rotation noise gives a tool (1e-4 rad) moves a capsule's edges by
// far less than their noise. The measurement depends on the flange and the
// sensor only through H_S^-1 H_F, so the flange at p_F + delta is the sensor
// at p_S - delta:
//
//   r(q, p, ..., u) = m(q, p - L u, ...),   dr/du = -(dm/dp) L.
//
// Parameters: the measurement's (the sensor position second), then u (3).
// L is read at each evaluation (the estimator updates it with the tool).
class RobotShiftedCost final : public ceres::CostFunction {
 public:
  RobotShiftedCost(const ceres::CostFunction* measurement, const Eigen::Matrix3d* sqrt_covariance);

  bool Evaluate(const double* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  const ceres::CostFunction* measurement_;  // Not owned.
  const Eigen::Matrix3d* sqrt_covariance_;  // Not owned.
};

// The prior of a robot shift's u: r = u.
class RobotShiftPrior final : public ceres::SizedCostFunction<3, 3> {
 public:
  bool Evaluate(const double* const* parameters, double* residuals,
                double** jacobians) const override;
};

}  // namespace beamcal

#endif  // BEAMCAL_RESIDUALS_ROBOT_SHIFT_H_
