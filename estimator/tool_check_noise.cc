#include "estimator/tool_check_noise.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "core/geometry.h"
#include "core/text.h"
#include "estimator/calibration_problem.h"
#include "estimator/chi_square.h"
#include "estimator/fit_report.h"

namespace beamcal {

Eigen::MatrixXd StayCovariance(const Eigen::Vector3d& sigma_tcp, const RobotNoise& robot,
                               const Eigen::Matrix3d& sensor_rotation,
                               const Eigen::Matrix3d& flange_rotation,
                               const Eigen::Vector3d& tcp_in_flange, int count) {
  const Eigen::Matrix3d shared =
      RobotNoiseCovariance(robot, sensor_rotation, flange_rotation, tcp_in_flange);
  Eigen::MatrixXd q(3 * count, 3 * count);
  for (int i = 0; i < count; ++i)
    for (int j = 0; j < count; ++j) q.block<3, 3>(3 * i, 3 * j) = shared;
  for (int i = 0; i < count; ++i) q.block<3, 3>(3 * i, 3 * i).diagonal() += sigma_tcp.cwiseAbs2();
  return q;
}

Eigen::MatrixXd StayWhitening(const Eigen::MatrixXd& covariance) {
  const Eigen::LLT<Eigen::MatrixXd> llt(0.5 * (covariance + covariance.transpose()));
  const Eigen::Index n = covariance.rows();
  return llt.matrixL().solve(Eigen::MatrixXd::Identity(n, n));
}

// The chi-square has dof 3 N - 3 T - r (the prior's rows and the stored
// state cancel). The excess per axis at the TCP beyond the noise used,
// e^2 = sigma^2 (chi2 / dof - 1), is named as the robot repeatability it
// would be (sigma_p = e, or a rotation noise across the tool's arm on two of
// three axes, sigma_rot |t| sqrt(2/3) = e), as the joint estimate's misfit
// does. A warning, not a refusal: the shifts' tests stand, but flag too often.
std::optional<std::string> MisfitWarning(double chi2, int dof, double sigma_mm, double arm_mm,
                                         bool robot_declared) {
  constexpr double kMisfitP = 1e-3;
  if (dof <= 0 || !(ChiSquareSurvival(chi2, dof) < kMisfitP)) return std::nullopt;
  const double ratio = chi2 / dof;
  std::string w = "the check's residuals are too large for its noise (chi-square " +
                  FormatNumber("%.3g", chi2) + " for " + std::to_string(dof) +
                  " dof): they imply about " + FormatNumber("%.2g", sigma_mm * std::sqrt(ratio)) +
                  " mm per located coordinate where the sensor" +
                  (robot_declared ? " and the declared robot give " : " gives ") +
                  (robot_declared ? "more than " : "") + FormatNumber("%.2g", sigma_mm) +
                  " mm, so the tests flag too often";
  if (robot_declared) return w;
  const double excess = sigma_mm * std::sqrt(std::max(0.0, ratio - 1.0));
  return w + "; " + RobotNoiseCause(excess, arm_mm) +
         ": declare it in the check session (robot: {sigma_p, sigma_rot_deg})";
}

}  // namespace beamcal
