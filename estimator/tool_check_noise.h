// The noise of a tool check's located TCPs with the robot's pose noise
// (docs/CHECK.md, "Noise"): the located TCPs of one stay of the robot (the
// consecutive locates at one logged pose of one tool, StayLengths) share one
// robot error, so they are whitened together as one block.
#ifndef BEAMCAL_ESTIMATOR_TOOL_CHECK_NOISE_H_
#define BEAMCAL_ESTIMATOR_TOOL_CHECK_NOISE_H_

#include <Eigen/Core>
#include <optional>
#include <string>

#include "core/session.h"

namespace beamcal {

// The covariance in {S} of the `count` located TCPs of one stay (3 count
// rows, locate by locate): each has the sensor's diag(sigma_tcp^2) of its
// own, and all share the robot's RobotNoiseCovariance(robot, R_S, R_F, t):
//
//   Q = I_count (x) diag(sigma_tcp^2) + 1 1^T (x) C_robot.
Eigen::MatrixXd StayCovariance(const Eigen::Vector3d& sigma_tcp, const RobotNoise& robot,
                               const Eigen::Matrix3d& sensor_rotation,
                               const Eigen::Matrix3d& flange_rotation,
                               const Eigen::Vector3d& tcp_in_flange, int count);

// W = L^-1 for the Cholesky factor Q = L L^T: W Q W^T = I, so W r is white
// and |W r|^2 = r^T Q^-1 r. Q must be positive definite (the sensor's share
// makes it so).
Eigen::MatrixXd StayWhitening(const Eigen::MatrixXd& covariance);

// A warning where a check's fit has residuals too large for the noise used
// (p < 1e-3 for its chi-square with `dof`), else nullopt. It names the noise
// they imply and, where the robot's noise is not declared, the robot
// repeatability the excess would be (`sigma_mm`: the sensor's per located
// coordinate, largest axis; `arm_mm`: the longest checked tool).
std::optional<std::string> MisfitWarning(double chi2, int dof, double sigma_mm, double arm_mm,
                                         bool robot_declared);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_TOOL_CHECK_NOISE_H_
