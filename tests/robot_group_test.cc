// Measurements that share one robot pose error (issue 17): the located TCPs
// of one stay of the robot and the edges of one locate are whitened together
// (CorrelatedRowsCost); a block left out is tested given the group's
// others.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <random>

#include "bench/simulation.h"
#include "estimator/calibration_problem.h"
#include "estimator/covariance.h"
#include "estimator/joint_estimator.h"
#include "sim/scenario.h"
#include "sim/synthetic.h"
#include "tests/synthetic.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

// Rz(90 deg) and Rx(90 deg), exact.
Eigen::Matrix3d RotZ90() { return (Eigen::Matrix3d() << 0, -1, 0, 1, 0, 0, 0, 0, 1).finished(); }
Eigen::Matrix3d RotX90() { return (Eigen::Matrix3d() << 1, 0, 0, 0, 0, -1, 0, 1, 0).finished(); }

// The paper plan's session on a simulated cell whose robot has 0.02 mm and
// 0.005 deg of repeatability (declared), the sensor noise-free.
void NoiseFreeWithRobotNoise(uint64_t seed, const std::string& scenario, Session* session) {
  SimulationOptions o;
  o.scenario = scenario;
  o.seed = seed;
  o.noise_free = true;
  o.cell.robot_repeatability_mm = 0.02;
  o.cell.robot_repeatability_deg = 0.005;
  const StatusOr<SimulationRun> run = Simulate(o);
  ASSERT_TRUE(run.ok() && run->procedure.status.ok());
  *session = run->trial.session;
}

// Two located TCPs at one logged pose (R_S = Rz(90), R_F = Rx(90), t = (0,
// 0, 300)), each measured as predicted - d_i.
struct TwoLocates {
  Session session;
  CalibrationParameters x;
  Eigen::Vector3d d1{0.01, -0.02, 0.03}, d2{-0.015, 0.005, 0.02};
  Eigen::Matrix3d sensor_covariance, robot_covariance;

  TwoLocates() {
    session.tools = {{"pin", 1.0, std::nullopt}};
    session.robot = RobotNoise{0.02, 0.005};
    const Eigen::Vector3d sigma(0.004, 0.005, 0.007);
    session.sensor.sigma_tcp_xyz = sigma;
    const Pose sensor(Eigen::Quaterniond(RotZ90()), Eigen::Vector3d(610, 110, 300));
    const Eigen::Vector3d t(0, 0, 300);
    Observation o;
    o.tool = "pin";
    o.base_from_flange = Pose(Eigen::Quaterniond(RotX90()), Eigen::Vector3d(600, 100, 700));
    const Eigen::Vector3d predicted = sensor.Inverse() * (o.base_from_flange * t);
    for (const Eigen::Vector3d& d : {d1, d2}) {
      o.id = std::to_string(session.observations.size());
      o.tcp_in_sensor = predicted - d;
      session.observations.push_back(o);
    }
    x = CalibrationParameters::FromSession(session);
    x.base_from_sensor = sensor;
    x.tcp_in_flange[0] = t;
    sensor_covariance = sigma.cwiseAbs2().asDiagonal();
    robot_covariance = RobotNoiseCovariance(*session.robot, RotZ90(), RotX90(), t);
  }
};

double SquaredSum(const BlockVectors& residuals) {
  double sum = 0.0;
  for (size_t b = 0; b < residuals.size(); ++b) sum += residuals[b].squaredNorm();
  return sum;
}

// By hand: with one robot error e common to both, d_i = e + s_i. The
// deviations d_i - dbar are free of e and independent of dbar, whose
// covariance is S / 2 + C, so -2 log L (up to a constant) is
//   sum_i (d_i - dbar)^T S^-1 (d_i - dbar) + dbar^T (S / 2 + C)^-1 dbar,
// what the two blocks' squares add up to.
TEST(RobotGroupTest, AStayOfTwoCarriesItsLikelihoodExactly) {
  TwoLocates t;
  CalibrationProblem problem(t.session, t.x, ProblemOptions::WithNoiseOf(t.session));
  ASSERT_EQ(problem.robot_groups().size(), 1u);
  EXPECT_EQ(problem.robot_groups()[0].blocks, (std::vector<int>{0, 1}));
  const Eigen::Matrix3d& s = t.sensor_covariance;
  const Eigen::Vector3d mean = 0.5 * (t.d1 + t.d2);
  const double expected = (t.d1 - mean).dot(s.inverse() * (t.d1 - mean)) +
                          (t.d2 - mean).dot(s.inverse() * (t.d2 - mean)) +
                          mean.dot((0.5 * s + t.robot_covariance).inverse() * mean);
  const BlockVectors r = problem.BlockResiduals();
  EXPECT_NEAR(SquaredSum(r), expected, 1e-9 * expected);
  // Each block, by hand in the sensor's whitening (W_S = S^-1/2, r_i = W_S
  // d_i, B = W_S C W_S): its deviation from the stay's mean as it is, plus
  // the mean with the robot's share, (I + 2 B)^-1/2 rbar.
  const Eigen::Matrix3d w_s = s.cwiseSqrt().inverse();
  const Eigen::Matrix3d b = w_s * t.robot_covariance * w_s;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(Eigen::Matrix3d::Identity() + 2 * b);
  const Eigen::Vector3d rbar = w_s * mean;
  const Eigen::Vector3d share = eigen.operatorInverseSqrt() * rbar;
  EXPECT_THAT(Eigen::Vector3d(r[0]), VectorNear(Eigen::Vector3d(w_s * t.d1 - rbar + share), 1e-9));
  EXPECT_THAT(Eigen::Vector3d(r[1]), VectorNear(Eigen::Vector3d(w_s * t.d2 - rbar + share), 1e-9));
  // The errors in mm are the measurements' own, not whitened.
  EXPECT_THAT(Eigen::Vector3d(problem.BlockErrorsMm()[1]), VectorNear(t.d2, 1e-12));
}

// A locate left out is tested given the stay's others: by hand, d2 given d1
// has mean C (S + C)^-1 d1 and covariance S + C - C (S + C)^-1 C (the joint
// covariance of (d1, d2) is [S + C, C; C, S + C]). The one left in is alone.
TEST(RobotGroupTest, ALeftOutLocateIsTestedGivenItsStay) {
  TwoLocates t;
  CalibrationProblem problem(t.session, t.x, ProblemOptions::WithNoiseOf(t.session));
  problem.SetOutliers({false, true}, {});
  const Eigen::Matrix3d total = t.sensor_covariance + t.robot_covariance;
  const Eigen::Matrix3d& c = t.robot_covariance;
  const Eigen::Vector3d innovation = t.d2 - c * total.inverse() * t.d1;
  const double expected = innovation.dot((total - c * total.inverse() * c).inverse() * innovation);
  const BlockVectors r = problem.BlockResiduals();
  EXPECT_NEAR(r[1].squaredNorm(), expected, 1e-9 * expected);
  const double first = t.d1.dot(total.inverse() * t.d1);
  EXPECT_NEAR(r[0].squaredNorm(), first, 1e-9 * first);
  // Back in, the stay whitens as before.
  problem.SetOutliers({}, {});
  CalibrationProblem fresh(t.session, t.x, ProblemOptions::WithNoiseOf(t.session));
  EXPECT_NEAR(SquaredSum(problem.BlockResiduals()), SquaredSum(fresh.BlockResiduals()), 1e-12);
}

// The robot's error seen through a located TCP's Jacobian is
// RobotNoiseCovariance's closed form R_S^T (sp^2 I + sr^2 [a]x [a]x^T) R_S.
TEST(RobotGroupTest, RobotPoseJacobianOfALocatedTcpIsTheClosedForm) {
  std::mt19937_64 rng(21);
  for (int trial = 0; trial < 5; ++trial) {
    const Scenario s = RandomScenario(&rng);
    GeneralMotionOptions g;
    g.robot = RobotNoise{0.03, 0.007};
    const Session session = MakeGeneralSession(s, g, &rng);
    const CalibrationParameters x = TruthParameters(s);
    CalibrationProblem problem(session, x, ProblemOptions::WithNoiseOf(session));
    const Eigen::Vector3d sigma = *session.sensor.TcpSigma();
    const double sr = 0.007 * kDegToRad;
    Eigen::Matrix<double, 6, 1> variance;
    variance << Eigen::Vector3d::Constant(0.03 * 0.03), Eigen::Vector3d::Constant(sr * sr);
    for (const CalibrationProblem::Block& b : problem.blocks()) {
      const Observation& o = session.observations[b.observation];
      const Eigen::MatrixXd g_mm = sigma.asDiagonal() * problem.RobotPoseJacobian(b);
      const Eigen::Matrix3d from_jacobian = g_mm * variance.asDiagonal() * g_mm.transpose();
      const Eigen::Matrix3d closed_form =
          RobotNoiseCovariance(*session.robot, x.base_from_sensor.RotationMatrix(),
                               o.base_from_flange.RotationMatrix(), x.tcp_in_flange[0]);
      EXPECT_LT((from_jacobian - closed_form).norm(), 1e-9 * closed_form.norm());
    }
  }
}

// The same Jacobian for an edge, against the edge's residual with the
// locate's flange pose moved to (Exp(dtheta) R_F, p_F + dp) (central
// differences, h = 1e-4 mm and 1e-6 rad: their truncation is h^2 times the
// residual's curvature, far below 1e-4 of a derivative of order 1-1000).
TEST(RobotGroupTest, RobotPoseJacobianOfAnEdgeIsTheFlangePerturbation) {
  Session session;
  ASSERT_NO_FATAL_FAILURE(NoiseFreeWithRobotNoise(1, "paper", &session));
  const CalibrationParameters x = TruthOf(session);
  ProblemOptions options = ProblemOptions::WithNoiseOf(session);
  options.measurements = MeasurementKind::kEdges;
  CalibrationProblem problem(session, x, options);
  ASSERT_TRUE(problem.has_robot_noise());
  int checked = 0;
  for (size_t i = 0; i < session.observations.size() && checked < 3; ++i) {
    if (session.observations[i].edges.empty()) continue;
    ++checked;
    for (int axis = 0; axis < 6; ++axis) {
      const double h = axis < 3 ? 1e-4 : 1e-6;
      BlockVectors moved[2];
      for (int side = 0; side < 2; ++side) {
        Session copy = session;
        copy.robot.reset();
        Pose& flange = copy.observations[i].base_from_flange;
        const double step = side ? h : -h;
        if (axis < 3) {
          flange.translation[axis] += step;
        } else {
          flange.rotation =
              Eigen::AngleAxisd(step, Eigen::Vector3d::Unit(axis - 3)) * flange.rotation;
        }
        ProblemOptions plain = options;
        plain.robot_noise = false;
        moved[side] = CalibrationProblem(copy, x, plain).BlockResiduals();
      }
      for (size_t b = 0; b < problem.blocks().size(); ++b) {
        const CalibrationProblem::Block& block = problem.blocks()[b];
        if (block.observation != static_cast<int>(i)) continue;
        const double numeric = (moved[1][b](0) - moved[0][b](0)) / (2 * h);
        const double analytic = problem.RobotPoseJacobian(block)(0, axis);
        EXPECT_NEAR(analytic, numeric, 1e-4 * std::max(1.0, std::abs(numeric)))
            << "observation " << i << " edge " << block.edge << " axis " << axis;
      }
    }
  }
  EXPECT_EQ(checked, 3);
}

// A stay with edges carries the robot's error as an unknown (the edges
// respond to it nonlinearly). Its information for the calibration is the
// Schur complement over the unknowns, which for the linearized problem is
// by Woodbury the marginal one: per stay J^T (I + J_p C J_p^T)^-1 J, J the
// stay's rows (the error held), J_p their sensor-position columns (the TCP
// displaced by delta is the sensor displaced by -delta) and C the robot's
// covariance of the TCP in {B} (RobotNoiseCovariance with R_S = I).
TEST(RobotGroupTest, ShiftInformationIsTheMarginalOfEachStay) {
  Session session;
  ASSERT_NO_FATAL_FAILURE(NoiseFreeWithRobotNoise(1, "paper", &session));
  const CalibrationParameters x = TruthOf(session);
  ProblemOptions options = ProblemOptions::WithNoiseOf(session);
  options.measurements = MeasurementKind::kEdges;
  CalibrationProblem problem(session, x, options);
  ASSERT_TRUE(problem.has_robot_shifts());
  int num_residuals = 0;
  const StatusOr<Eigen::MatrixXd> information = problem.Information(&num_residuals);
  const StatusOr<Eigen::MatrixXd> jacobian = problem.Jacobian();
  ASSERT_TRUE(information.ok() && jacobian.ok());
  EXPECT_EQ(num_residuals, jacobian->rows());
  std::vector<int> first_row(problem.blocks().size(), 0);
  for (size_t b = 1; b < problem.blocks().size(); ++b)
    first_row[b] = first_row[b - 1] + problem.blocks()[b - 1].size;
  Eigen::MatrixXd expected = Eigen::MatrixXd::Zero(information->rows(), information->cols());
  std::vector<bool> in_group(problem.blocks().size(), false);
  for (const CalibrationProblem::RobotGroup& group : problem.robot_groups()) {
    ASSERT_NE(group.shift, nullptr);
    Eigen::MatrixXd j(group.blocks.size(), jacobian->cols());
    for (size_t m = 0; m < group.blocks.size(); ++m) {
      ASSERT_EQ(problem.blocks()[group.blocks[m]].size, 1);
      j.row(m) = jacobian->row(first_row[group.blocks[m]]);
      in_group[group.blocks[m]] = true;
    }
    const Observation& first = session.observations[problem.blocks()[group.blocks[0]].observation];
    const Eigen::Matrix3d c =
        RobotNoiseCovariance(group.noise, Eigen::Matrix3d::Identity(),
                             first.base_from_flange.RotationMatrix(), x.tcp_in_flange[0]);
    const Eigen::MatrixXd jp = j.middleCols(ParameterLayout::kPosition, 3);
    const Eigen::MatrixXd q =
        Eigen::MatrixXd::Identity(j.rows(), j.rows()) + jp * c * jp.transpose();
    expected += j.transpose() * q.llt().solve(j);
  }
  for (size_t b = 0; b < problem.blocks().size(); ++b)
    if (!in_group[b])
      for (int i = 0; i < problem.blocks()[b].size; ++i)
        expected += jacobian->row(first_row[b] + i).transpose() * jacobian->row(first_row[b] + i);
  EXPECT_LT((*information - expected).norm(), 1e-9 * expected.norm());
}

// Noise-free edges with the robot's noise declared: the estimate is exact
// (the robot's errors fit to none) and the tool's sigma is above the one
// that takes the robot as exact.
TEST(RobotGroupTest, NoiseFreeEdgesAreRecoveredExactlyWithRobotNoiseDeclared) {
  for (uint64_t seed : {1, 2, 3}) {
    Session session;
    ASSERT_NO_FATAL_FAILURE(NoiseFreeWithRobotNoise(seed, "random", &session));
    const CalibrationParameters truth = TruthOf(session);
    JointEstimatorOptions edges;
    edges.measurements = MeasurementKind::kEdges;
    const StatusOr<CalibrationResult> r = EstimateJoint(session, edges);
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_THAT(r->base_from_sensor, PoseNear(truth.base_from_sensor, 1e-6, 1e-6));
    EXPECT_THAT(r->tools[0].offset, VectorNear(truth.tcp_in_flange[0], 1e-6));
    session.robot.reset();
    const StatusOr<CalibrationResult> exact = EstimateJoint(session, edges);
    ASSERT_TRUE(exact.ok()) << exact.status().message();
    for (int a = 0; a < 3; ++a) EXPECT_GT(*r->tools[0].sigma[a], *exact->tools[0].sigma[a]);
  }
}

// `poses` logged poses of general motion, `repeats` located TCPs at each:
// the robot reaches each pose once (one error per stay), the sensor adds its
// noise per locate.
Session StaySession(const Scenario& s, int poses, int repeats, const RobotNoise& robot,
                    double sigma, std::mt19937_64* rng) {
  GeneralMotionOptions g;
  g.poses = poses;
  g.sigma = Eigen::Vector3d::Zero();
  Session exact = MakeGeneralSession(s, g, rng);
  std::normal_distribution<double> normal(0.0, 1.0);
  Session session = exact;
  session.observations.clear();
  session.robot = robot;
  session.sensor.sigma_tcp_xyz.reset();
  session.sensor.sigma_tcp = sigma;
  for (const Observation& logged : exact.observations) {
    const Pose reached = ReachedPose(logged.base_from_flange, robot, [&] { return normal(*rng); });
    for (int r = 0; r < repeats; ++r) {
      Observation o = logged;
      o.id = std::to_string(session.observations.size());
      o.tcp_in_sensor = TrueTcpInSensor(s, reached) +
                        sigma * Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng));
      session.observations.push_back(o);
    }
  }
  return session;
}

// A gross error of 0.06 mm (12 sigma_tcp) in one locate of a stay of 4. The
// robot's error at the TCP is about 0.033 mm per axis (0.02 mm and 0.005 deg
// at a tool of up to 300 mm), so against the stay's whitening S + 4 C each
// locate's error would look 1 sigma large; given the stay's other three
// (whose mean pins the robot's error down to sigma_tcp / sqrt(3)), it is 10
// sigma: an outlier every time.
TEST(RobotGroupTest, AGrossErrorInOneLocateOfAStayIsAnOutlier) {
  std::mt19937_64 rng(22);
  for (int trial = 0; trial < 10; ++trial) {
    const Scenario s = RandomScenario(&rng);
    Session session = StaySession(s, 12, 4, RobotNoise{0.02, 0.005}, 0.005, &rng);
    const int bad = 4 * (trial % 12) + trial % 4;
    (*session.observations[bad].tcp_in_sensor)[trial % 3] += 0.06;
    const StatusOr<CalibrationResult> r = EstimateJoint(session, JointEstimatorOptions());
    ASSERT_TRUE(r.ok()) << "trial " << trial << ": " << r.status().message();
    const std::vector<std::string>& outliers = r->residuals.outliers;
    EXPECT_NE(std::find(outliers.begin(), outliers.end(), std::to_string(bad)), outliers.end())
        << "trial " << trial;
  }
}

}  // namespace
}  // namespace beamcal
