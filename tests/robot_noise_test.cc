// Robot pose noise in the located TCP's model (issue 17).
#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "bench/simulation.h"
#include "estimator/calibration_problem.h"
#include "estimator/covariance.h"
#include "estimator/joint_estimator.h"
#include "sim/scenario.h"
#include "tests/synthetic.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

// Rz(90 deg) and Rx(90 deg), exact.
Eigen::Matrix3d RotZ90() { return (Eigen::Matrix3d() << 0, -1, 0, 1, 0, 0, 0, 0, 1).finished(); }
Eigen::Matrix3d RotX90() { return (Eigen::Matrix3d() << 1, 0, 0, 0, 0, -1, 0, 1, 0).finished(); }

// By hand: t = (0, 0, 300) turned by Rx(90) is a = (0, -300, 0). Rotation
// noise moves the TCP across a only: sigma_rot^2 (|a|^2 I - a a^T) =
// sigma_rot^2 diag(9e4, 0, 9e4), plus sigma_p^2 on every axis of {B}. R_S =
// Rz(90) takes x_S to y_B and y_S to -x_B, so R_S^T diag(u, v, w) R_S =
// diag(v, u, w): in {S} the arm lies along x and the noise across it is in y
// and z.
TEST(RobotNoiseTest, CovarianceOfOneLocatedTcpByHand) {
  const RobotNoise robot{0.02, 0.005};
  const double sp2 = 0.02 * 0.02;
  const double across = std::pow(0.005 * kDegToRad * 300.0, 2);
  const Eigen::Matrix3d c =
      RobotNoiseCovariance(robot, RotZ90(), RotX90(), Eigen::Vector3d(0, 0, 300));
  const Eigen::Vector3d expected(sp2, sp2 + across, sp2 + across);
  EXPECT_LT((c - Eigen::Matrix3d(expected.asDiagonal())).norm(), 1e-18);
}

// A session of one located TCP at R_S = Rz(90), R_F = Rx(90), t = (0, 0,
// 300): its point block whitens with C = diag(sigma_tcp^2) + the robot's
// (above), and its residual is d^T C^-1 d for d = predicted - measured.
TEST(RobotNoiseTest, PointBlockWhitensWithTheTotalCovariance) {
  Session session;
  session.tools = {{"pin", 1.0, std::nullopt}};
  session.robot = RobotNoise{0.02, 0.005};
  session.sensor.sigma_tcp_xyz = Eigen::Vector3d(0.004, 0.005, 0.007);
  Observation o;
  o.id = "a";
  o.tool = "pin";
  o.base_from_flange = Pose(Eigen::Quaterniond(RotX90()), Eigen::Vector3d(600, 100, 700));
  const Pose sensor(Eigen::Quaterniond(RotZ90()), Eigen::Vector3d(610, 110, 300));
  const Eigen::Vector3d t(0, 0, 300);
  const Eigen::Vector3d d(0.01, -0.02, 0.03);
  o.tcp_in_sensor = sensor.Inverse() * (o.base_from_flange * t) - d;
  session.observations = {o};
  CalibrationParameters x = CalibrationParameters::FromSession(session);
  x.base_from_sensor = sensor;
  x.tcp_in_flange[0] = t;
  CalibrationProblem problem(session, x, ProblemOptions::WithNoiseOf(session));
  ASSERT_TRUE(problem.has_robot_noise());
  const double sp2 = 0.02 * 0.02;
  const double across = std::pow(0.005 * kDegToRad * 300.0, 2);
  const Eigen::Vector3d variance = Eigen::Vector3d(sp2, sp2 + across, sp2 + across) +
                                   Eigen::Vector3d(0.004, 0.005, 0.007).cwiseAbs2();
  // C is diagonal here, so is its Cholesky factor: r = d / sqrt(C) per axis.
  const Eigen::VectorXd r = problem.BlockResiduals()[0];
  EXPECT_THAT(Eigen::Vector3d(r), VectorNear(d.cwiseQuotient(variance.cwiseSqrt()), 1e-9));
  EXPECT_NEAR(r.squaredNorm(), d.cwiseAbs2().cwiseQuotient(variance).sum(), 1e-9);
}

// Consecutive observations at one logged pose of one tool are one stay of
// the robot: they share its error. A pose met again after another, a
// different tool or different robot noise start a new stay.
TEST(RobotNoiseTest, StaysAreRunsOfOneLoggedPose) {
  Session session;
  session.tools = {{"a", 1.0, std::nullopt}, {"b", 1.0, std::nullopt}};
  const Pose p1(Eigen::Quaterniond::Identity(), Eigen::Vector3d(600, 100, 700));
  const Pose p2(Eigen::Quaterniond::Identity(), Eigen::Vector3d(600, 100, 701));
  const struct {
    const char* tool;
    Pose pose;
    bool robot;
  } rows[] = {{"a", p1, false}, {"a", p1, false}, {"a", p1, false}, {"a", p2, false},
              {"a", p1, false}, {"b", p1, false}, {"b", p1, true},  {"b", p1, true}};
  for (const auto& row : rows) {
    Observation o;
    o.id = std::to_string(session.observations.size());
    o.tool = row.tool;
    o.base_from_flange = row.pose;
    o.tcp_in_sensor = Eigen::Vector3d::Zero();
    if (row.robot) o.robot = RobotNoise{0.02, 0.005};
    session.observations.push_back(o);
  }
  EXPECT_EQ(StayLengths(session), (std::vector<int>{3, 3, 3, 1, 1, 1, 2, 2}));
}

// k located TCPs of one stay carry the information of their mean, whose
// covariance is S / k + C_robot: with the robot error common to all, the
// tool's information from k repeats at a pose is (S / k + C)^-1 summed over
// the poses, never k times one locate's.
TEST(RobotNoiseTest, RepeatedLocatesAtOnePoseDoNotAverageTheRobotNoise) {
  std::mt19937_64 rng(11);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.robot = RobotNoise{0.02, 0.005};
  const Session once = MakeGeneralSession(s, g, &rng);
  Session thrice = once;
  thrice.observations.clear();
  for (const Observation& o : once.observations)
    for (int k = 0; k < 3; ++k) thrice.observations.push_back(o);
  for (size_t i = 0; i < thrice.observations.size(); ++i)
    thrice.observations[i].id = std::to_string(i);
  const CalibrationParameters x = TruthParameters(s);
  CalibrationProblem a(once, x, ProblemOptions::WithNoiseOf(once));
  CalibrationProblem b(thrice, x, ProblemOptions::WithNoiseOf(thrice));
  const StatusOr<Eigen::MatrixXd> ia = a.Information(nullptr);
  const StatusOr<Eigen::MatrixXd> ib = b.Information(nullptr);
  ASSERT_TRUE(ia.ok() && ib.ok());
  // By hand, per pose: 3 (S + 3 C)^-1 = (S / 3 + C)^-1, the same as one
  // locate of sensor covariance S / 3.
  Session third = once;
  third.sensor.sigma_tcp_xyz = *once.sensor.TcpSigma() / std::sqrt(3.0);
  CalibrationProblem c(third, x, ProblemOptions::WithNoiseOf(third));
  const StatusOr<Eigen::MatrixXd> ic = c.Information(nullptr);
  ASSERT_TRUE(ic.ok());
  EXPECT_LT((*ib - *ic).norm(), 1e-9 * ic->norm());
  EXPECT_LT(ib->trace(), 3.0 * ia->trace());
}

// Robot noise declared as 0 takes the path of no robot noise: the same
// estimate and covariance, number for number.
TEST(RobotNoiseTest, ZeroRobotNoiseGivesTodaysResultsExactly) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 5; ++trial) {
    const Scenario s = RandomScenario(&rng);
    const Session plain = MakeGeneralSession(s, GeneralMotionOptions(), &rng);
    Session zero = plain;
    zero.robot = RobotNoise{0.0, 0.0};
    zero.observations[1].robot = RobotNoise{0.0, 0.0};
    const StatusOr<CalibrationResult> a = EstimateJoint(plain, JointEstimatorOptions());
    const StatusOr<CalibrationResult> b = EstimateJoint(zero, JointEstimatorOptions());
    ASSERT_TRUE(a.ok()) << a.status().message();
    ASSERT_TRUE(b.ok()) << b.status().message();
    EXPECT_EQ(a->base_from_sensor.translation, b->base_from_sensor.translation);
    EXPECT_EQ(a->base_from_sensor.rotation.coeffs(), b->base_from_sensor.rotation.coeffs());
    EXPECT_EQ(a->tools[0].offset, b->tools[0].offset);
    EXPECT_EQ(a->covariance, b->covariance);
    EXPECT_EQ(a->residuals.rms, b->residuals.rms);
  }
}

// With the sensor's noise not declared, one variance factor stands for all
// of it: a declared robot noise is not used (the estimate is the one
// without it), and the result says so.
TEST(RobotNoiseTest, RobotNoiseWithoutTheSensorsIsNotUsedAndSaysSo) {
  std::mt19937_64 rng(11);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.robot = RobotNoise{0.02, 0.005};
  Session declared = MakeGeneralSession(s, g, &rng);
  ASSERT_TRUE(declared.robot.has_value());
  declared.sensor.sigma_tcp.reset();
  declared.sensor.sigma_tcp_xyz.reset();
  Session plain = declared;
  plain.robot.reset();
  const StatusOr<CalibrationResult> a = EstimateJoint(declared, JointEstimatorOptions());
  const StatusOr<CalibrationResult> b = EstimateJoint(plain, JointEstimatorOptions());
  ASSERT_TRUE(a.ok()) << a.status().message();
  ASSERT_TRUE(b.ok()) << b.status().message();
  EXPECT_EQ(a->tools[0].offset, b->tools[0].offset);
  const auto says = [](const CalibrationResult& r) {
    for (const std::string& w : r.warnings)
      if (w.find("the declared robot noise is not used") != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(says(*a));
  EXPECT_FALSE(says(*b));
}

// The whitening of a point without robot noise is diag(1 / sigma) itself:
// the residual is (predicted - measured) / sigma per axis.
TEST(RobotNoiseTest, PointWithoutRobotNoiseIsWhitenedPerAxis) {
  std::mt19937_64 rng(8);
  const Scenario s = RandomScenario(&rng);
  const Session session = MakeGeneralSession(s, GeneralMotionOptions(), &rng);
  const CalibrationParameters x = TruthParameters(s);
  CalibrationProblem problem(session, x, ProblemOptions::WithNoiseOf(session));
  EXPECT_FALSE(problem.has_robot_noise());
  const BlockVectors r = problem.BlockResiduals();
  const Eigen::Vector3d sigma = *session.sensor.TcpSigma();
  for (size_t i = 0; i < session.observations.size(); ++i) {
    const Observation& o = session.observations[i];
    const Eigen::Vector3d predicted =
        x.base_from_sensor.RotationMatrix().transpose() *
        (o.base_from_flange.RotationMatrix() * x.tcp_in_flange[0] + o.base_from_flange.translation -
         x.base_from_sensor.translation);
    const Eigen::Vector3d expected =
        sigma.cwiseInverse().asDiagonal() * (predicted - *o.tcp_in_sensor);
    // The two differ by the order of the products only: coordinates of
    // ~1000 mm round to ~1e-13 mm per operation, over sigma >= 0.005 mm a few
    // 1e-11 whitened.
    EXPECT_LT((r[i] - expected).norm(), 1e-9);
  }
}

// Noise-free data with robot noise declared: the estimate is exact (the
// whitening changes the weights, not the minimum), and the reported sigma
// of the tool grows with the robot's noise.
TEST(RobotNoiseTest, NoiseFreeDataAreRecoveredExactlyWithRobotNoiseDeclared) {
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 10; ++trial) {
    const Scenario s = RandomScenario(&rng);
    GeneralMotionOptions g;
    g.sigma = Eigen::Vector3d::Zero();
    g.write_sigma = false;
    Session session = MakeGeneralSession(s, g, &rng);
    session.sensor.sigma_tcp = 0.01;
    const StatusOr<CalibrationResult> exact_robot = EstimateJoint(session, JointEstimatorOptions());
    session.robot = RobotNoise{0.02, 0.005};
    const StatusOr<CalibrationResult> r = EstimateJoint(session, JointEstimatorOptions());
    ASSERT_TRUE(exact_robot.ok()) << exact_robot.status().message();
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_THAT(r->base_from_sensor, PoseNear(s.base_from_sensor, 1e-6, 1e-6));
    EXPECT_THAT(r->tools[0].offset, VectorNear(s.tools[0].tcp_in_flange, 1e-6));
    for (int a = 0; a < 3; ++a) EXPECT_GT(*r->tools[0].sigma[a], *exact_robot->tools[0].sigma[a]);
  }
}

// Robot noise the session leaves out, with the sensor's sigma declared: the
// position noise alone is 2 sigma per axis, so the whitened RMS is at least
// sqrt(1 + 2^2) = 2.2, over 63 dof (24 poses) a chi-square near 300 whose
// survival is below 1e-15; where it makes outliers, the robust scale of the
// 72 components (at least 2.2 against a limit of 1 + 5 x 1.17 / sqrt(72) =
// 1.69) names the noise: refused every time, naming the implied noise and
// the field.
TEST(RobotNoiseTest, UndeclaredRobotNoiseIsRefusedNamingIt) {
  std::mt19937_64 rng(10);
  for (int trial = 0; trial < 20; ++trial) {
    const Scenario s = RandomScenario(&rng);
    GeneralMotionOptions g;
    g.poses = 24;
    g.robot = RobotNoise{0.02, 0.005};
    g.write_robot = false;
    const Session session = MakeGeneralSession(s, g, &rng);
    ASSERT_FALSE(session.robot.has_value());
    const StatusOr<CalibrationResult> r = EstimateJoint(session, JointEstimatorOptions());
    ASSERT_FALSE(r.ok()) << "trial " << trial << ": " << r->residuals.outliers.size()
                         << " outliers, residual RMS " << r->residuals.rms << " mm, sigma "
                         << r->tools[0].sigma[0].value_or(-1) << " mm";
    EXPECT_EQ(r.status().code(), StatusCode::kNotConverged);
    const std::string& m = r.status().message();
    EXPECT_NE(m.find("the residuals imply noise of about"), std::string::npos) << m;
    EXPECT_NE(m.find("robot pose noise is the usual cause"), std::string::npos) << m;
    EXPECT_NE(m.find("robot.sigma_p"), std::string::npos) << m;
    EXPECT_NE(m.find("robot.sigma_rot_deg"), std::string::npos) << m;
  }
}

// The same at 12 poses, where the robust scale's limit is twice the declared
// noise: the outliers the undeclared noise makes are too many for the
// declared noise and lie within the limit at the residuals' spread
// (OutliersOfTheNoise). Measured: 2 of 200 sessions answered with GCC's
// arithmetic and 6 with clang's (borderline sessions go either way), 15
// without that test (3 with the spread from the components' median rather
// than the blocks'). A rate of 2-3% gives a count of 4-6 +- 2.4: the bound
// of 11 is 2 standard errors above 6, and below the 15 of before.
TEST(RobotNoiseTest, UndeclaredRobotNoiseAtTwelvePosesIsRarelyAnswered) {
  std::mt19937_64 rng(10);
  int answered = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Scenario s = RandomScenario(&rng);
    GeneralMotionOptions g;
    g.poses = 12;
    g.robot = RobotNoise{0.02, 0.005};
    g.write_robot = false;
    const StatusOr<CalibrationResult> r =
        EstimateJoint(MakeGeneralSession(s, g, &rng), JointEstimatorOptions());
    if (r.ok()) {
      ++answered;
      continue;
    }
    EXPECT_NE(r.status().message().find("robot pose noise is the usual cause"), std::string::npos)
        << "trial " << trial << ": " << r.status().message();
  }
  std::printf("12 poses, robot noise undeclared: %d of 200 answered\n", answered);
  EXPECT_LE(answered, 11);
}

// The edges of one locate share its pose's robot error (whitened together,
// robot_group_test.cc): an estimate from them is answered, and its reported
// sigma of the tool is above the one that takes the robot as exact.
TEST(RobotNoiseTest, EdgesWithRobotNoiseCarryItInTheirCovariance) {
  SimulationOptions o;
  o.cell.robot_repeatability_mm = 0.02;
  o.cell.robot_repeatability_deg = 0.005;
  const StatusOr<SimulationRun> run = Simulate(o);
  ASSERT_TRUE(run.ok() && run->procedure.status.ok());
  Session session = run->trial.session;
  ASSERT_TRUE(session.robot.has_value());
  JointEstimatorOptions edges;
  edges.measurements = MeasurementKind::kEdges;
  edges.initialization = Initialization::kGiven;
  edges.initial = TruthOf(session);
  const StatusOr<CalibrationResult> with_robot = EstimateJoint(session, edges);
  ASSERT_TRUE(with_robot.ok()) << with_robot.status().message();
  EXPECT_EQ(with_robot->method, "joint-edges");
  session.robot.reset();
  // The same fit with the robot taken as exact may be refused as a misfit;
  // its covariance at the truth is the comparison.
  ProblemOptions exact_robot = ProblemOptions::WithNoiseOf(session);
  exact_robot.measurements = MeasurementKind::kEdges;
  const StatusOr<CramerRaoBound> exact =
      ComputeCramerRaoBound(session, TruthOf(session), exact_robot);
  ASSERT_TRUE(exact.ok());
  const double exact_rmse = exact->ToolRmse(session.tools[0].name);
  double reported = 0.0;
  for (const auto& sigma : with_robot->tools[0].sigma) reported += std::pow(*sigma, 2);
  EXPECT_GT(std::sqrt(reported), exact_rmse);
}

}  // namespace
}  // namespace beamcal
