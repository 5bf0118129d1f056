#include "estimator/joint_estimator.h"

#include <gtest/gtest.h>

#include <random>

#include "ceres/covariance.h"
#include "estimator/covariance.h"
#include "sim/scenario.h"
#include "tests/synthetic.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

// Noise-free data: the estimate is exact up to the solver's tolerances.
constexpr double kExactMm = 1e-6;
constexpr double kExactDeg = 1e-6;

Session NoiseFreeGeneralSession(const Scenario& s, std::mt19937_64* rng) {
  GeneralMotionOptions options;
  options.sigma = Eigen::Vector3d::Zero();
  options.write_sigma = false;
  Session session = MakeGeneralSession(s, options, rng);
  session.sensor.sigma_tcp = 0.01;  // The noise the estimator assumes.
  return session;
}

void ExpectExact(const CalibrationResult& r, const Scenario& s) {
  EXPECT_THAT(r.base_from_sensor, PoseNear(s.base_from_sensor, kExactDeg, kExactMm));
  ASSERT_EQ(r.tools.size(), s.tools.size());
  EXPECT_THAT(r.tools[0].offset, VectorNear(s.tools[0].tcp_in_flange, kExactMm));
}

TEST(JointEstimatorTest, NoiseFreeGeneralMotionsAreRecoveredExactly) {
  std::mt19937_64 rng(1);
  for (int trial = 0; trial < 20; ++trial) {
    const Scenario s = RandomScenario(&rng);
    const Session session = NoiseFreeGeneralSession(s, &rng);
    JointEstimatorOptions options;
    options.initialization = Initialization::kLinear;
    JointEstimate details;
    const StatusOr<CalibrationResult> r = EstimateJoint(session, options, &details);
    ASSERT_TRUE(r.ok()) << r.status().message();
    ExpectExact(*r, s);
    EXPECT_EQ(details.initialization, "linear");
    EXPECT_TRUE(r->residuals.outliers.empty());
    EXPECT_EQ(r->rank, 9);
    EXPECT_TRUE(r->unobservable.empty());
    ASSERT_TRUE(r->truth_error.has_value());
    EXPECT_LT(r->truth_error->tool_offset_mm[0].second.norm(), kExactMm);
  }
}

TEST(JointEstimatorTest, ConvergesFromAPerturbedStart) {
  std::mt19937_64 rng(2);
  const Scenario s = RandomScenario(&rng);
  const Session session = NoiseFreeGeneralSession(s, &rng);
  JointEstimatorOptions options;
  options.initialization = Initialization::kGiven;
  CalibrationParameters start = TruthParameters(s);
  start.base_from_sensor.rotation = Eigen::Quaterniond(ExpSO3(Eigen::Vector3d(0.05, -0.03, 0.1))) *
                                    start.base_from_sensor.rotation;
  start.base_from_sensor.translation += Eigen::Vector3d(5, -3, 4);
  start.tcp_in_flange[0] += Eigen::Vector3d(-4, 2, 6);
  options.initial = start;
  const StatusOr<CalibrationResult> r = EstimateJoint(session, options);
  ASSERT_TRUE(r.ok()) << r.status().message();
  ExpectExact(*r, s);
}

// The information of the point model written out by hand, for one tool:
// with y = R_F t + p_F - p and R = Exp(theta) R0, r = W R^T y - W m has
//   dr/dtheta = W R0^T [y]_x,  dr/dp = -W R0^T,  dr/dt = W R0^T R_F.
Eigen::MatrixXd HandInformation(const Session& session, const CalibrationParameters& x,
                                const Eigen::Vector3d& sigma) {
  Eigen::MatrixXd info = Eigen::MatrixXd::Zero(9, 9);
  const Eigen::Matrix3d r0t = x.base_from_sensor.RotationMatrix().transpose();
  const Eigen::Matrix3d w = sigma.cwiseInverse().asDiagonal();
  for (const Observation& o : session.observations) {
    const Eigen::Vector3d y =
        o.base_from_flange * x.tcp_in_flange[0] - x.base_from_sensor.translation;
    Eigen::Matrix<double, 3, 9> j;
    j << w * r0t * Skew(y), -w * r0t, w * r0t * o.base_from_flange.RotationMatrix();
    info += j.transpose() * j;
  }
  return info;
}

TEST(JointEstimatorTest, CovarianceIsTheInverseOfTheHandInformation) {
  std::mt19937_64 rng(3);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.sigma = Eigen::Vector3d(0.004, 0.005, 0.008);
  const Session session = MakeGeneralSession(s, g, &rng);
  JointEstimate details;
  const StatusOr<CalibrationResult> r = EstimateJoint(session, JointEstimatorOptions(), &details);
  ASSERT_TRUE(r.ok()) << r.status().message();
  const Eigen::MatrixXd expected = HandInformation(session, details.parameters, g.sigma).inverse();
  ASSERT_EQ(r->covariance.rows(), 9);
  const double rel = (r->covariance - expected).norm() / expected.norm();
  EXPECT_LT(rel, 1e-8) << "ceres::Covariance (x4 on rotation) vs hand information";
  // Sigmas are the square roots of the diagonal, in mm and degrees.
  EXPECT_NEAR(*r->tools[0].sigma[2], std::sqrt(expected(8, 8)), 1e-12);
  EXPECT_NEAR(*r->sensor_rot_sigma_deg[1], std::sqrt(expected(1, 1)) * kRadToDeg, 1e-12);
  EXPECT_EQ(r->covariance_labels[6], "tool.x");
}

// ceres::Covariance (DENSE_SVD of the Jacobian) in the tangent space of the
// quaternion manifold, converted to full angles (x2 on the rotation rows):
// the reference for ParameterCovariance at full rank.
Eigen::MatrixXd CeresCovariance(CalibrationProblem* problem) {
  ceres::Covariance::Options options;
  options.algorithm_type = ceres::DENSE_SVD;
  ceres::Covariance covariance(options);
  const std::vector<const double*> blocks(problem->estimated_blocks().begin(),
                                          problem->estimated_blocks().end());
  EXPECT_TRUE(covariance.Compute(blocks, &problem->problem()));
  const int n = problem->num_tangent();
  Eigen::MatrixXd tangent(n, n);
  EXPECT_TRUE(covariance.GetCovarianceMatrixInTangentSpace(blocks, tangent.data()));
  const Eigen::VectorXd to_physical = problem->layout().TangentToPhysical();
  return to_physical.asDiagonal() * tangent * to_physical.asDiagonal();
}

TEST(JointEstimatorTest, CovarianceAndPseudoInverseMatchCeresCovarianceAtFullRank) {
  // ParameterCovariance, and its rank-deficient path forced on a full-rank
  // problem, agree with ceres::Covariance.
  std::mt19937_64 rng(4);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  const Session session = MakeGeneralSession(s, g, &rng);
  ProblemOptions po;
  po.sigma_tcp = g.sigma;
  CalibrationProblem problem(session, TruthParameters(s), po);
  const StatusOr<Eigen::MatrixXd> information = problem.Information(nullptr);
  ASSERT_TRUE(information.ok()) << information.status().message();
  const Eigen::MatrixXd& info = *information;
  const StatusOr<Observability> analyzed = AnalyzeObservability(problem, session);
  ASSERT_TRUE(analyzed.ok()) << analyzed.status().message();
  Observability full = *analyzed;
  ASSERT_TRUE(full.complete());
  const Eigen::MatrixXd reference = CeresCovariance(&problem);
  const StatusOr<Eigen::MatrixXd> covariance = ParameterCovariance(problem, info, full);
  Observability forced = full;
  forced.num_parameters = full.num_parameters + 1;  // No longer "complete": pseudo-inverse path.
  const StatusOr<Eigen::MatrixXd> pinv = ParameterCovariance(problem, info, forced);
  ASSERT_TRUE(covariance.ok() && pinv.ok());
  EXPECT_LT((reference - *covariance).norm() / reference.norm(), 1e-8);
  EXPECT_LT((reference - *pinv).norm() / reference.norm(), 1e-8);
}

TEST(JointEstimatorTest, TranslationsOnlyAreUnobservable) {
  std::mt19937_64 rng(5);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.max_rotation_deg = 0.0;
  const Session session = MakeGeneralSession(s, g, &rng);
  const StatusOr<CalibrationResult> r = EstimateJoint(session, JointEstimatorOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnobservable);
  EXPECT_NE(r.status().message().find(
                "tool tool: its offset and the sensor position cannot be separated"),
            std::string::npos)
      << r.status().message();
  EXPECT_NE(r.status().message().find("add rotations about two non-parallel axes"),
            std::string::npos);
}

// Arcs about vertical axes through several flange positions, plus
// translations: everything but the tool's z and the sensor's height.
Session VerticalRotationsSession(const Scenario& s, std::mt19937_64* rng) {
  Session session = s.SessionSkeleton();
  session.sensor.sigma_tcp = 0.01;
  const Eigen::Vector3d sigma = Eigen::Vector3d::Constant(0.01);
  const Pose start = s.start_base_from_flange;
  int id = 0;
  for (const Eigen::Vector3d& move : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(15, 5, 10)}) {
    for (double angle_deg : {-6.0, 0.0, 6.0, 12.0}) {
      // Rotate about the vertical through the flange origin, after moving it.
      const Eigen::Quaterniond rz(
          Eigen::AngleAxisd(angle_deg * kDegToRad, Eigen::Vector3d::UnitZ()));
      const Pose flange(rz * start.rotation, start.translation + move);
      session.observations.push_back(
          PointObservation(s, flange, "v" + std::to_string(id++), sigma, rng));
    }
  }
  return session;
}

TEST(JointEstimatorTest, VerticalRotationsWithoutHeightPriorAreUnobservable) {
  std::mt19937_64 rng(6);
  Scenario s = RandomScenario(&rng);
  // Keep the tool short enough that +-12 deg arcs stay inside the sensor.
  s.tools[0].tcp_in_flange = Eigen::Vector3d(20, -15, 250);
  s.start_base_from_flange =
      FlangeForTcp(s, s.start_base_from_flange.rotation, Eigen::Vector3d(0, 0, 40));
  Session session = VerticalRotationsSession(s, &rng);
  const StatusOr<CalibrationResult> r = EstimateJoint(session, JointEstimatorOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnobservable);
  EXPECT_NE(
      r.status().message().find("offset along (0.000, 0.000, 1.000) in {B} and the sensor position "
                                "along it move together"),
      std::string::npos)
      << r.status().message();
  EXPECT_NE(r.status().message().find("or give priors.sensor_height"), std::string::npos);

  // The height prior resolves it.
  session.priors.sensor_height = HeightPrior{s.base_from_sensor.translation.z(), 0.01};
  const StatusOr<CalibrationResult> with_prior = EstimateJoint(session, JointEstimatorOptions());
  ASSERT_TRUE(with_prior.ok()) << with_prior.status().message();
  // Noise 0.01 mm, 8 points: errors well under 0.1 mm (>10 sigma of the bound).
  EXPECT_THAT(with_prior->tools[0].offset, VectorNear(s.tools[0].tcp_in_flange, 0.1));
}

// The TCP held at one sensor point, the flange rotated about it.
Session PivotSession(const Scenario& s, std::mt19937_64* rng) {
  Session session = s.SessionSkeleton();
  session.sensor.sigma_tcp = 0.01;
  const Eigen::Vector3d tcp = TrueTcpInSensor(s, s.start_base_from_flange);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int j = 0; j < 10; ++j) {
    const Eigen::Vector3d axis = Eigen::Vector3d(u(*rng), u(*rng), u(*rng)).normalized();
    const Eigen::Quaterniond rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(j == 0 ? 0.0 : 0.4 * u(*rng), axis)) *
        s.start_base_from_flange.rotation;
    session.observations.push_back(PointObservation(s, FlangeForTcp(s, rotation, tcp),
                                                    "pivot" + std::to_string(j),
                                                    Eigen::Vector3d::Constant(0.01), rng));
  }
  return session;
}

TEST(JointEstimatorTest, PivotLikeSessionNamesTheRotationAndAllowPartialGivesTheTool) {
  std::mt19937_64 rng(7);
  const Scenario s = RandomScenario(&rng);
  const Session session = PivotSession(s, &rng);
  const StatusOr<CalibrationResult> refused = EstimateJoint(session, JointEstimatorOptions());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kUnobservable);
  EXPECT_NE(refused.status().message().find(
                "sensor rotation is undetermined: the TCP was always located at "
                "one point of the sensor"),
            std::string::npos)
      << refused.status().message();

  JointEstimatorOptions partial;
  partial.allow_partial = true;
  const StatusOr<CalibrationResult> r = EstimateJoint(session, partial);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->rank, 6);
  for (int i = 0; i < 3; ++i) {
    EXPECT_FALSE(r->sensor_rot_sigma_deg[i].has_value());
    ASSERT_TRUE(r->tools[0].sigma[i].has_value());
  }
  // The tool offset is determined by the pivot alone: within 5 of its sigmas.
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(r->tools[0].offset(i), s.tools[0].tcp_in_flange(i), 5.0 * *r->tools[0].sigma[i])
        << i;
}

TEST(JointEstimatorTest, GrossOutliersAreNamedAndDropped) {
  std::mt19937_64 rng(8);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.poses = 30;
  Session session = MakeGeneralSession(s, g, &rng);
  // 10%: three points off by 0.5 to 1 mm.
  const std::vector<int> bad = {4, 13, 22};
  for (int i : bad) *session.observations[i].tcp_in_sensor += Eigen::Vector3d(0.5, -0.3, 0.6);
  const StatusOr<CalibrationResult> r = EstimateJoint(session, JointEstimatorOptions());
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->residuals.outliers, (std::vector<std::string>{"pose-4", "pose-13", "pose-22"}));
  // Plain least squares on the 27 inliers: within 5 sigma of the truth.
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(r->tools[0].offset(i), s.tools[0].tcp_in_flange(i), 5.0 * *r->tools[0].sigma[i])
        << i;
}

TEST(JointEstimatorTest, MoreThanAThirdOutliersIsRefused) {
  std::mt19937_64 rng(9);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.poses = 12;
  Session session = MakeGeneralSession(s, g, &rng);
  std::normal_distribution<double> n(0.0, 2.0);
  for (int i = 0; i < 6; ++i)
    *session.observations[2 * i + 1].tcp_in_sensor += Eigen::Vector3d(n(rng), n(rng), n(rng));
  const StatusOr<CalibrationResult> r = EstimateJoint(session, JointEstimatorOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotConverged);
  EXPECT_NE(r.status().message().find("observations do not fit the model"), std::string::npos)
      << r.status().message();
}

TEST(JointEstimatorTest, UnknownNoiseIsEstimatedAndScalesTheCovariance) {
  std::mt19937_64 rng(10);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.poses = 60;
  g.sigma = Eigen::Vector3d::Constant(0.02);
  g.write_sigma = false;
  const Session unknown = MakeGeneralSession(s, g, &rng);
  Session known = unknown;
  known.sensor.sigma_tcp = 0.02;
  JointEstimate du, dk;
  const StatusOr<CalibrationResult> ru = EstimateJoint(unknown, JointEstimatorOptions(), &du);
  const StatusOr<CalibrationResult> rk = EstimateJoint(known, JointEstimatorOptions(), &dk);
  ASSERT_TRUE(ru.ok() && rk.ok()) << ru.status().message() << rk.status().message();
  EXPECT_FALSE(du.sigma_known);
  // Same estimate (to the solver's precision); covariance scaled by s0^2,
  // which for 180 - 9 dof is within 3 x sqrt(2 / 171) = 0.32 of (0.02)^2
  // relative.
  EXPECT_THAT(ru->tools[0].offset, VectorNear(rk->tools[0].offset, kExactMm));
  const double ratio = du.covariance(6, 6) / dk.covariance(6, 6);
  EXPECT_NEAR(ratio, 1.0, 0.32);
  EXPECT_NEAR(du.variance_factor * du.sigma_tcp.x() * du.sigma_tcp.x(), 0.02 * 0.02,
              0.32 * 0.02 * 0.02);
}

TEST(JointEstimatorTest, ChiSquareQuantilesByTable) {
  EXPECT_NEAR(ChiSquareQuantile(1, 0.999), 10.828, 1e-3);
  EXPECT_NEAR(ChiSquareQuantile(3, 0.999), 16.266, 1e-3);
  EXPECT_NEAR(ChiSquareQuantile(3, 0.95), 7.815, 1e-3);
}

TEST(JointEstimatorTest, CramerRaoBoundEqualsTheCovarianceAtTheTruth) {
  std::mt19937_64 rng(11);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  const Session session = MakeGeneralSession(s, g, &rng);
  ProblemOptions po;
  po.sigma_tcp = g.sigma;
  const StatusOr<CramerRaoBound> bound = ComputeCramerRaoBound(session, TruthParameters(s), po);
  ASSERT_TRUE(bound.ok());
  const Eigen::MatrixXd expected = HandInformation(session, TruthParameters(s), g.sigma).inverse();
  EXPECT_LT((bound->covariance - expected).norm() / expected.norm(), 1e-8);
  EXPECT_NEAR(bound->ToolRmse("tool"), std::sqrt(expected.block<3, 3>(6, 6).trace()), 1e-12);
}

}  // namespace
}  // namespace beamcal
