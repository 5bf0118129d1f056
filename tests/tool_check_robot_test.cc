// beamcal check with robot pose noise, on cases computed by hand: the
// whitening of one located TCP and of one stay, and the shift's covariance
// of a one-locate check.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>

#include "core/geometry.h"
#include "estimator/calibration_problem.h"
#include "estimator/tool_check.h"
#include "estimator/tool_check_noise.h"
#include "tests/check_util.h"

namespace beamcal {
namespace {

Eigen::Matrix3d RotX90() {
  return Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
}
Eigen::Matrix3d RotZ90() {
  return Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// The flange turned 90 deg about x puts the 300 mm tool along -y of {B}; the
// sensor turned 90 deg about z sees {B}'s y as its -x. The rotation noise
// moves the TCP across the tool only: along x and z of {B}, which are y and
// z of {S}. So the robot's covariance in {S} is
// diag(sp^2, sp^2 + (sr L)^2, sp^2 + (sr L)^2), L = 300 mm, and the total
// adds the sensor's sigma^2 per axis: diagonal, as its Cholesky factor.
struct HandCase {
  const Eigen::Vector3d sigma{0.004, 0.005, 0.007};
  const RobotNoise robot{0.02, 0.005};
  const Eigen::Vector3d t{0, 0, 300};
  Eigen::Vector3d Variance() const {
    const double sp2 = 0.02 * 0.02, across = std::pow(0.005 * kDegToRad * 300.0, 2);
    return Eigen::Vector3d(sp2, sp2 + across, sp2 + across) + sigma.cwiseAbs2();
  }
  Eigen::Vector3d Robot() const { return Variance() - sigma.cwiseAbs2(); }
};

TEST(ToolCheckRobotTest, PointWhitensWithTheTotalCovariance) {
  const HandCase h;
  const Eigen::MatrixXd q = StayCovariance(h.sigma, h.robot, RotZ90(), RotX90(), h.t, 1);
  ASSERT_EQ(q.rows(), 3);
  EXPECT_LT((q - Eigen::MatrixXd(h.Variance().asDiagonal())).norm(), 1e-15);
  EXPECT_LT((q.topLeftCorner<3, 3>() - (RobotNoiseCovariance(h.robot, RotZ90(), RotX90(), h.t) +
                                        Eigen::Matrix3d(h.sigma.cwiseAbs2().asDiagonal())))
                .norm(),
            1e-15);
  const Eigen::Vector3d r(0.01, -0.02, 0.03);
  const Eigen::VectorXd w = StayWhitening(q) * r;
  EXPECT_LT((w - r.cwiseQuotient(h.Variance().cwiseSqrt())).norm(), 1e-12);
  EXPECT_NEAR(w.squaredNorm(), r.cwiseAbs2().cwiseQuotient(h.Variance()).sum(), 1e-12);
}

// Two locates of one stay share the robot's error c per axis: per axis
// Q = [[s^2 + c, c], [c, s^2 + c]]. Equal residuals r: r^T Q^-1 r =
// 2 r^2 / (s^2 + 2 c); opposite ones see the sensor alone: 2 r^2 / s^2.
TEST(ToolCheckRobotTest, StayOfTwoSharesTheRobotsError) {
  const HandCase h;
  const Eigen::MatrixXd q = StayCovariance(h.sigma, h.robot, RotZ90(), RotX90(), h.t, 2);
  ASSERT_EQ(q.rows(), 6);
  const Eigen::MatrixXd w = StayWhitening(q);
  EXPECT_LT((w * q * w.transpose() - Eigen::MatrixXd::Identity(6, 6)).norm(), 1e-9);
  const Eigen::Vector3d r(0.01, -0.02, 0.03);
  Eigen::VectorXd same(6), opposite(6);
  same << r, r;
  opposite << r, -r;
  const Eigen::Vector3d s2 = h.sigma.cwiseAbs2(), c = h.Robot();
  EXPECT_NEAR((w * same).squaredNorm(), (2.0 * r.cwiseAbs2()).cwiseQuotient(s2 + 2.0 * c).sum(),
              1e-9);
  EXPECT_NEAR((w * opposite).squaredNorm(), (2.0 * r.cwiseAbs2()).cwiseQuotient(s2).sum(), 1e-6);
}

// `count` locates of u at the flange upright 60 mm below the sensor origin.
Session Locates(const Eigen::Vector3d& u, double sigma, int count) {
  Session s;
  s.tools.push_back(Tool{"torch", 0.6, std::nullopt});
  s.sensor.sigma_tcp = sigma;
  s.robot = RobotNoise{0.02, 0.005};
  for (int i = 0; i < count; ++i) {
    Observation o;
    o.id = "check-" + std::to_string(i);
    o.tool = "torch";
    o.base_from_flange = Pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -60));
    o.tcp_in_sensor = u;
    s.observations.push_back(o);
  }
  return s;
}

// tool_check_test's OneLocateByHand with the robot: d = m - m0 is exact
// and its covariance gains the robot's at the offset now (the stored offset
// plus d: the re-whitened lever arm), with R_S = R_F = I:
//   C_robot = sp^2 I + sr^2 (|t|^2 I - t t^T),  t = (0.05, -0.03, 100.04).
// Two locates at the one pose (a stay) halve the sensor's share only.
TEST(ToolCheckRobotTest, ShiftCovarianceGainsTheRobotsAtTheOffsetNow) {
  const double sigma = 0.01, sigma_t = 0.02, sigma_p = 0.01, sigma_r = 1e-4;
  const Eigen::Vector3d m0(0, 0, 40), shift(0.05, -0.03, 0.04);
  const Eigen::Vector3d u = m0 + shift, t = Eigen::Vector3d(0, 0, 100) + shift;
  const double sr = 0.005 * kDegToRad;
  const Eigen::Matrix3d robot =
      0.02 * 0.02 * Eigen::Matrix3d::Identity() +
      sr * sr * (t.squaredNorm() * Eigen::Matrix3d::Identity() - t * t.transpose());
  const Eigen::Matrix3d stored =
      (sigma_t * sigma_t + sigma_p * sigma_p) * Eigen::Matrix3d::Identity() +
      sigma_r * sigma_r * (u.squaredNorm() * Eigen::Matrix3d::Identity() - u * u.transpose());
  for (const int count : {1, 2}) {
    const StatusOr<ToolCheckReport> r =
        CheckTools(HandCalibration(sigma_r, sigma_p, sigma_t), Locates(u, sigma, count));
    ASSERT_TRUE(r.ok()) << r.status().message();
    const ToolShiftResult& s = r->tools[0];
    const Eigen::Matrix3d expected =
        stored + robot + sigma * sigma / count * Eigen::Matrix3d::Identity();
    EXPECT_LT((s.shift_mm - shift).norm(), 1e-9) << count;
    EXPECT_LT((s.covariance - expected).norm(), 1e-12) << count;
    EXPECT_NEAR(s.chi2, shift.dot(expected.inverse() * shift), 1e-8) << count;
    EXPECT_EQ(s.verdict, "unchanged");
  }
}

// chi2 60 for 6 dof at sigma 0.01 mm: 0.01 sqrt(10) = 0.032 mm implied, an
// excess of 0.01 sqrt(9) = 0.03 mm per axis: robot.sigma_p 0.03 mm, or
// 0.03 / (300 sqrt(2/3)) rad = 0.0070 deg on a 300 mm tool.
TEST(ToolCheckRobotTest, MisfitNamesTheRobotNoiseItImplies) {
  const std::optional<std::string> w = MisfitWarning(60.0, 6, 0.01, 300.0, false);
  ASSERT_TRUE(w.has_value());
  for (const char* part :
       {"chi-square 60 for 6 dof", "about 0.032 mm", "the sensor gives 0.01 mm",
        "robot pose noise is the usual cause", "robot.sigma_p 0.03 mm",
        "robot.sigma_rot_deg 0.007 deg on this 300 mm tool", "robot: {sigma_p, sigma_rot_deg}"})
    EXPECT_NE(w->find(part), std::string::npos) << part << " in " << *w;
  const std::optional<std::string> declared = MisfitWarning(60.0, 6, 0.01, 300.0, true);
  ASSERT_TRUE(declared.has_value());
  EXPECT_EQ(declared->find("usual cause"), std::string::npos) << *declared;
  // chi2 = dof fits (p 0.42); no dof, no test.
  EXPECT_FALSE(MisfitWarning(6.0, 6, 0.01, 300.0, false).has_value());
  EXPECT_FALSE(MisfitWarning(60.0, 0, 0.01, 300.0, false).has_value());
}

}  // namespace
}  // namespace beamcal
