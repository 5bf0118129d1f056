#include "estimator/observability.h"

#include <gtest/gtest.h>

#include <random>

#include "bench/simulation.h"
#include "core/geometry.h"
#include "core/session_io.h"
#include "estimator/covariance.h"
#include "estimator/estimate.h"

namespace beamcal {
namespace {

Eigen::Matrix3d AxisAngle(const Eigen::Vector3d& axis, double angle_deg) {
  return Eigen::AngleAxisd(angle_deg * kDegToRad, axis.normalized()).toRotationMatrix();
}

// A hand-made cell: sensor yawed 30 deg and tilted 2 deg, one tool.
const Pose kSensor(Eigen::Quaterniond(AxisAngle(Eigen::Vector3d::UnitZ(), 30.0) *
                                      AxisAngle(Eigen::Vector3d::UnitX(), 2.0)),
                   Eigen::Vector3d(600.0, 150.0, 250.0));
const Eigen::Vector3d kTool(10.0, -20.0, 200.0);
// The flange pointing down with the TCP near the sensor's origin.
const Eigen::Matrix3d kDown = AxisAngle(Eigen::Vector3d::UnitX(), 180.0);

Session Skeleton(double sigma) {
  Session s;
  s.sensor.sigma_tcp = sigma;
  s.tools.push_back(Tool{"pin", 0.5, std::nullopt});
  return s;
}

// A noise-free observation at flange rotation `rotation` with the TCP at
// `tcp_in_sensor`.
void Add(Session* s, const Eigen::Matrix3d& rotation, const Eigen::Vector3d& tcp_in_sensor) {
  Observation o;
  o.id = "o" + std::to_string(s->observations.size());
  o.tool = "pin";
  const Eigen::Vector3d tcp_in_base = kSensor * tcp_in_sensor;
  o.base_from_flange = Pose(Eigen::Quaterniond(rotation), tcp_in_base - rotation * kTool);
  o.tcp_in_sensor = tcp_in_sensor;
  s->observations.push_back(o);
}

CalibrationParameters Truth(const Session& s) {
  CalibrationParameters x = CalibrationParameters::FromSession(s);
  x.base_from_sensor = kSensor;
  x.tcp_in_flange[0] = kTool;
  return x;
}

Observability Analyze(const Session& s, const CalibrationParameters& x) {
  CalibrationProblem problem(s, x, ProblemOptions::WithNoiseOf(s));
  StatusOr<Observability> obs = AnalyzeObservability(problem, s);
  EXPECT_TRUE(obs.ok()) << obs.status().message();
  return obs.ok() ? *obs : Observability();
}

// The null space in the physical metric (full angles in rad at kLeverArmMm).
Eigen::MatrixXd Physical(const Observability& obs) {
  return ParameterLayout{(obs.num_parameters - 6) / 3, 0, false}.TangentToMetric().asDiagonal() *
         obs.null_space;
}

// Translations along x, y, z of {B} from the start pose, TCPs 20 mm apart.
void AddTranslations(Session* s, const Eigen::Matrix3d& rotation) {
  for (const Eigen::Vector3d& d : {Eigen::Vector3d(0, 0, 40), Eigen::Vector3d(20, 0, 40),
                                   Eigen::Vector3d(0, 20, 40), Eigen::Vector3d(0, 0, 60)})
    Add(s, rotation, d);
}

// The translations and three rotations about z of {B}: one rotation axis.
Session OneAxisSession() {
  Session s = Skeleton(0.01);
  AddTranslations(&s, kDown);
  for (double angle : {20.0, -25.0, 40.0})
    Add(&s, AxisAngle({0, 0, 1}, angle) * kDown, {5, -3, 45});
  return s;
}

TEST(ObservabilityTest, PureTranslationsLeaveToolAndSensorPositionTogether) {
  Session s = Skeleton(0.01);
  AddTranslations(&s, kDown);
  const Observability obs = Analyze(s, Truth(s));
  EXPECT_EQ(obs.rank, 6);
  ASSERT_EQ(obs.null_space.cols(), 3);
  // e = R m + p - R_F t - p_F: the null directions are dp = R_F dt, no rotation.
  const Eigen::MatrixXd n = Physical(obs);
  EXPECT_LT(n.topRows(3).norm(), 1e-9);
  EXPECT_LT((n.middleRows(3, 3) - kDown * n.bottomRows(3)).norm(), 1e-9);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(obs.determined[i]) << i;
  for (int i = 3; i < 9; ++i) EXPECT_FALSE(obs.determined[i]) << i;
  ASSERT_EQ(obs.unobservable.size(), 1u);
  EXPECT_NE(obs.unobservable[0].find("cannot be separated"), std::string::npos);
}

TEST(ObservabilityTest, OneRotationAxisLeavesTheToolAlongItWithTheSensorPosition) {
  Session s = Skeleton(0.01);
  AddTranslations(&s, kDown);
  const Eigen::Vector3d a = Eigen::Vector3d::UnitZ();
  for (double angle : {20.0, -25.0, 40.0}) Add(&s, AxisAngle(a, angle) * kDown, {5, -3, 45});
  const Observability obs = Analyze(s, Truth(s));
  EXPECT_EQ(obs.rank, 8);
  ASSERT_EQ(obs.null_space.cols(), 1);
  // Rotations about a (in {B}) keep R_F^T a = kDown^T a: dt along it, dp = a.
  Eigen::VectorXd expected = Eigen::VectorXd::Zero(9);
  expected.segment<3>(3) = a;
  expected.segment<3>(6) = kDown.transpose() * a;
  expected.normalize();
  const Eigen::VectorXd n = Physical(obs).col(0);
  EXPECT_NEAR(std::abs(n.dot(expected)), 1.0, 1e-9) << n.transpose();
  ASSERT_EQ(obs.unobservable.size(), 1u);
  EXPECT_NE(obs.unobservable[0].find("sensor_height"), std::string::npos) << obs.unobservable[0];
}

TEST(ObservabilityTest, TwoRotationAxesDetermineAllNine) {
  Session s = Skeleton(0.01);
  AddTranslations(&s, kDown);
  for (double angle : {20.0, -25.0}) Add(&s, AxisAngle({0, 0, 1}, angle) * kDown, {5, -3, 45});
  for (double angle : {15.0, -10.0}) Add(&s, AxisAngle({1, 0, 0}, angle) * kDown, {-4, 6, 50});
  const Observability obs = Analyze(s, Truth(s));
  EXPECT_EQ(obs.rank, 9);
  EXPECT_TRUE(obs.complete());
  EXPECT_TRUE(obs.unobservable.empty());
  EXPECT_GT(obs.condition_number, 1.0);
  EXPECT_TRUE(std::isfinite(obs.condition_number));
}

TEST(ObservabilityTest, PivotLeavesTheSensorRotationAboutThePivotPoint) {
  Session s = Skeleton(0.01);
  const Eigen::Vector3d pivot(3.0, -2.0, 40.0);
  for (const Eigen::Vector3d& axis : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0),
                                      Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 1, 0)})
    for (double angle : {-20.0, 25.0}) Add(&s, AxisAngle(axis, angle) * kDown, pivot);
  const Observability obs = Analyze(s, Truth(s));
  EXPECT_EQ(obs.rank, 6);
  ASSERT_EQ(obs.null_space.cols(), 3);
  // Exp(dtheta) R with p + [R m]_x dtheta keeps R m + p: the tool is free of it.
  const Eigen::MatrixXd n = Physical(obs);
  const Eigen::MatrixXd dtheta = n.topRows(3) / kLeverArmMm;
  EXPECT_EQ(Eigen::JacobiSVD<Eigen::MatrixXd>(dtheta).rank(), 3);
  EXPECT_LT((n.middleRows(3, 3) - Skew(kSensor.rotation * pivot) * dtheta).norm(), 1e-9);
  EXPECT_LT(n.bottomRows(3).norm(), 1e-9);
  for (int i = 6; i < 9; ++i) EXPECT_TRUE(obs.determined[i]) << i;
  ASSERT_EQ(obs.unobservable.size(), 1u);
  EXPECT_NE(obs.unobservable[0].find("pivot-like"), std::string::npos) << obs.unobservable[0];
}

TEST(ObservabilityTest, PivotStaysUndeterminedAtAnEstimateWithMillimetreResiduals) {
  // Tracker-like: the flange poses are off by millimetres, so the residuals
  // at any estimate are too; the located TCP is still one point. J^T J at
  // the estimate would give the rotation the residuals as lever arms.
  Session s = Skeleton(0.5);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> mm(0.0, 2.0);
  for (int j = 0; j < 12; ++j) {
    Add(&s, AxisAngle(Eigen::Vector3d(1, j % 3, 1).normalized(), 3.0 * j - 15.0) * kDown,
        {0, 0, 40});
    s.observations.back().base_from_flange.translation +=
        Eigen::Vector3d(mm(rng), mm(rng), mm(rng));
  }
  CalibrationParameters x = Truth(s);
  x.tcp_in_flange[0] += Eigen::Vector3d(1.5, -2.0, 3.0);
  for (double scale : {1e-3, 1.0, 1e3}) {
    Session scaled = s;
    scaled.sensor.sigma_tcp = 0.5 * scale;
    const Observability obs = Analyze(scaled, x);
    EXPECT_EQ(obs.rank, 6) << scale;
    ASSERT_EQ(obs.unobservable.size(), 1u);
    EXPECT_NE(obs.unobservable[0].find("pivot-like"), std::string::npos) << obs.unobservable[0];
  }
}

TEST(ObservabilityTest, SmallTiltIsDeterminedButWeakWithItsSigma) {
  // Vertical rotations and a 0.5 deg tilt: the height is determined by the
  // geometry, poorly (sigma well above 1 mm at 0.01 mm noise).
  Session s = Skeleton(0.01);
  AddTranslations(&s, kDown);
  for (double angle : {20.0, -25.0}) Add(&s, AxisAngle({0, 0, 1}, angle) * kDown, {5, -3, 45});
  Add(&s, AxisAngle({1, 0, 0}, 0.5) * kDown, {0, 0, 45});
  CalibrationProblem problem(s, Truth(s), ProblemOptions::WithNoiseOf(s));
  const StatusOr<Observability> obs = AnalyzeObservability(problem, s);
  ASSERT_TRUE(obs.ok());
  EXPECT_TRUE(obs->complete());
  const StatusOr<Eigen::MatrixXd> info = problem.Information(nullptr);
  ASSERT_TRUE(info.ok());
  const StatusOr<Eigen::MatrixXd> cov = ParameterCovariance(problem, *info, *obs);
  ASSERT_TRUE(cov.ok());
  const std::vector<std::string> weak = WeakDirections(*cov, *obs, problem, s);
  ASSERT_FALSE(weak.empty());
  EXPECT_NE(weak[0].find("weakly determined: 1-sigma"), std::string::npos) << weak[0];
  // Sigma 1000 times smaller: the same rank, no warning.
  s.sensor.sigma_tcp = 1e-5;
  CalibrationProblem precise(s, Truth(s), ProblemOptions::WithNoiseOf(s));
  const StatusOr<Observability> same = AnalyzeObservability(precise, s);
  ASSERT_TRUE(same.ok());
  EXPECT_EQ(same->rank, obs->rank);
  const StatusOr<Eigen::MatrixXd> info2 = precise.Information(nullptr);
  const StatusOr<Eigen::MatrixXd> cov2 = ParameterCovariance(precise, *info2, *same);
  ASSERT_TRUE(cov2.ok());
  EXPECT_TRUE(WeakDirections(*cov2, *same, precise, s).empty());
}

TEST(ObservabilityTest, HeightPriorCompletesOneAxisAndATightPriorHidesNothing) {
  Session s = Skeleton(0.01);
  AddTranslations(&s, kDown);
  for (double angle : {20.0, -25.0, 40.0})
    Add(&s, AxisAngle({0, 0, 1}, angle) * kDown, {5, -3, 45});
  for (double prior_sigma : {1e-9, 0.02, 1e3}) {
    s.priors.sensor_height = HeightPrior{kSensor.translation.z(), prior_sigma};
    const Observability obs = Analyze(s, Truth(s));
    EXPECT_EQ(obs.rank, 9) << prior_sigma;
  }
}

TEST(ObservabilityTest, PaperSequenceIsDeterminedAtAnyDeclaredNoise) {
  // Issue 12: declared sigma_tcp_xyz 0.5 mm gave exit 3 ("add pure
  // translations") although the sequence has its three translations.
  SimulationOptions o;
  o.seed = 12;
  const StatusOr<TrialSession> t = SimulateTrial(o);
  ASSERT_TRUE(t.ok()) << t.status().message();
  for (double sigma : {0.003, 0.3, 0.5, 5.0}) {
    Session s = t->session;
    s.sensor.sigma_tcp_xyz = Eigen::Vector3d::Constant(sigma);
    EstimateOptions options;
    const StatusOr<CalibrationResult> r = Estimate(s, options);
    // A declared sigma below the true one is a misfit (exit 4), never exit 3.
    ASSERT_NE(r.status().code(), StatusCode::kUnobservable)
        << sigma << ": " << r.status().message();
    if (sigma >= 0.3) {
      ASSERT_TRUE(r.ok()) << sigma << ": " << r.status().message();
      EXPECT_EQ(r->rank, 9) << sigma;
      EXPECT_TRUE(r->unobservable.empty()) << sigma;
    }
  }
}

TEST(ObservabilityTest, ZeroColumnNullSpaceReproducerRunsClean) {
  // The reproducer of a zero-column null space (issue 18): runs clean.
  const StatusOr<Session> s =
      ReadSessionFile(std::string(BEAMCAL_TEST_DATA_DIR) + "/estimate-ub-observability.json");
  ASSERT_TRUE(s.ok()) << s.status().message();
  EstimateOptions options;
  options.joint.allow_partial = true;
  const StatusOr<CalibrationResult> r = Estimate(*s, options);
  if (r.ok()) {
    EXPECT_LE(r->rank, 9);
  }
}

// Past max_dense_rows the analysis keeps the R factor of the rows instead of
// the rows: the same rank, null space and indices as with every row held, to
// rounding (1e-9 relative: R^T R = J^T J to about 1e-15 of its norm here).
TEST(ObservabilityTest, ReducedRowsGiveTheSameAnalysisAsAllRows) {
  Session one_axis = OneAxisSession();
  Session with_prior = one_axis;
  with_prior.priors.sensor_height = HeightPrior{kSensor.translation.z(), 0.02};
  Session pivot = Skeleton(0.01);
  for (double angle : {0.0, 20.0, -25.0, 40.0})
    Add(&pivot, AxisAngle({1, 0, 2}, angle) * kDown, {5, -3, 45});
  Session two_axes = one_axis;
  for (double angle : {15.0, -30.0})
    Add(&two_axes, AxisAngle({1, 0, 0}, angle) * kDown, {2, 4, 41});
  for (const Session* s : {&one_axis, &with_prior, &pivot, &two_axes}) {
    CalibrationProblem problem(*s, Truth(*s), ProblemOptions::WithNoiseOf(*s));
    ObservabilityOptions reduced;
    reduced.max_dense_rows = 0;
    const StatusOr<Observability> all = AnalyzeObservability(problem, *s);
    const StatusOr<Observability> r = AnalyzeObservability(problem, *s, reduced);
    ASSERT_TRUE(all.ok() && r.ok());
    EXPECT_EQ(r->rank, all->rank);
    EXPECT_EQ(r->determined, all->determined);
    EXPECT_EQ(r->unobservable, all->unobservable);
    const Eigen::VectorXd& sa = all->scaled_singular_values;
    ASSERT_EQ(r->scaled_singular_values.size(), sa.size());
    EXPECT_LE((r->scaled_singular_values - sa).norm(), 1e-9 * sa.norm());
    EXPECT_NEAR(r->condition_number, all->condition_number, 1e-9 * all->condition_number);
    // The null spaces as projectors (a basis may turn within its span).
    const Eigen::MatrixXd pa = Physical(*all) * Physical(*all).transpose();
    const Eigen::MatrixXd pr = Physical(*r) * Physical(*r).transpose();
    EXPECT_LE((pr - pa).norm(), 1e-9) << all->rank;
  }
}

// DecideEdgeLag's analysis (rank_only) and the final one's (the information
// summed from the same evaluation): the same rank, null space and
// determined coordinates as the full analysis, and the very information of
// Information().
TEST(ObservabilityTest, RankOnlyAndTheSharedInformationMatchTheFullAnalysis) {
  Session one_axis = OneAxisSession();
  Session two_axes = one_axis;
  for (double angle : {15.0, -30.0})
    Add(&two_axes, AxisAngle({1, 0, 0}, angle) * kDown, {2, 4, 41});
  for (const Session* s : {&one_axis, &two_axes}) {
    CalibrationProblem problem(*s, Truth(*s), ProblemOptions::WithNoiseOf(*s));
    const StatusOr<Observability> all = AnalyzeObservability(problem, *s);
    ObservabilityOptions rank_only;
    rank_only.rank_only = true;
    InformationSum sum(problem.num_tangent());
    const StatusOr<Observability> r = AnalyzeObservability(
        problem, *s, rank_only,
        [&sum](const CalibrationProblem::Block*, int size, int width, const int* cols,
               const double* values) { sum.Add(size, width, cols, values); });
    ASSERT_TRUE(all.ok() && r.ok());
    EXPECT_EQ(r->rank, all->rank);
    EXPECT_EQ(r->determined, all->determined);
    EXPECT_EQ(r->null_space, all->null_space);
    EXPECT_TRUE(r->unobservable.empty());
    EXPECT_EQ(all->unobservable.empty(), all->complete());
    EXPECT_EQ(r->scaled_singular_values.size(), 0);
    int num_residuals = 0;
    const StatusOr<Eigen::MatrixXd> information = problem.Information(&num_residuals);
    StatusOr<Eigen::MatrixXd> summed = sum.Take();
    ASSERT_TRUE(information.ok() && summed.ok());
    EXPECT_EQ(*summed, *information);
    EXPECT_EQ(sum.num_rows(), num_residuals);
  }
}

}  // namespace
}  // namespace beamcal
