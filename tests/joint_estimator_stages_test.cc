#include "estimator/joint_estimator_stages.h"

#include <gtest/gtest.h>

#include <random>

#include "sim/scenario.h"
#include "tests/synthetic.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(JointEstimatorOptionsTest, DefaultsAreValid) {
  EXPECT_TRUE(JointEstimatorOptions().Check().ok()) << JointEstimatorOptions().Check().message();
}

TEST(JointEstimatorOptionsTest, CheckNamesTheFieldAndTheBound) {
  struct Case {
    void (*spoil)(JointEstimatorOptions*);
    std::string expected;
  };
  const std::vector<Case> cases = {
      {[](JointEstimatorOptions* o) { o->loss_scale = 0.0; },
       "JointEstimatorOptions.loss_scale: 0 is not > 0"},
      {[](JointEstimatorOptions* o) { o->outlier_probability = 1.0; },
       "JointEstimatorOptions.outlier_probability: 1 is not < 1"},
      {[](JointEstimatorOptions* o) { o->max_outlier_fraction = 1.5; },
       "JointEstimatorOptions.max_outlier_fraction: 1.5 is not <= 1"},
      {[](JointEstimatorOptions* o) { o->max_whitened_rms = -1.0; },
       "JointEstimatorOptions.max_whitened_rms: -1 is not > 0"},
      {[](JointEstimatorOptions* o) { o->observability.weak_sigma_mm = 0.0; },
       "JointEstimatorOptions.observability: ObservabilityOptions.weak_sigma_mm: 0 is not > 0"},
      {[](JointEstimatorOptions* o) { o->linear.rank_tolerance = 0.0; },
       "JointEstimatorOptions.linear: LinearInitializerOptions.rank_tolerance: 0 is not > 0"},
      {[](JointEstimatorOptions* o) { o->solver.max_num_iterations = -1; },
       "JointEstimatorOptions.solver: "},
      {[](JointEstimatorOptions* o) { o->initialization = Initialization::kGiven; },
       "JointEstimatorOptions.initial: missing"},
  };
  for (const Case& c : cases) {
    JointEstimatorOptions options;
    c.spoil(&options);
    const Status status = options.Check();
    EXPECT_EQ(status.code(), StatusCode::kInvalidInput) << c.expected;
    EXPECT_TRUE(Contains(status.message(), c.expected)) << status.message();
  }
}

TEST(JointEstimatorOptionsTest, EstimateJointReturnsTheCheckInsteadOfAborting) {
  std::mt19937_64 rng(1);
  const Scenario s = RandomScenario(&rng);
  const Session session = MakeGeneralSession(s, GeneralMotionOptions(), &rng);
  JointEstimatorOptions options;
  options.loss_scale = -2.0;
  const StatusOr<CalibrationResult> r = EstimateJoint(session, options);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
  EXPECT_TRUE(Contains(r.status().message(), "loss_scale: -2 is not > 0")) << r.status().message();
}

TEST(ParameterLayoutTest, IndicesByHand) {
  const ParameterLayout layout{2, 1};
  EXPECT_EQ(layout.Offset(0), 6);
  EXPECT_EQ(layout.Offset(1), 9);
  EXPECT_EQ(layout.Radius(0), 12);
  EXPECT_EQ(layout.size(), 13);
  const Eigen::VectorXd physical = layout.TangentToPhysical();
  const Eigen::VectorXd metric = layout.TangentToMetric();
  ASSERT_EQ(physical.size(), 13);
  for (int i = 0; i < 13; ++i) {
    // A rotation tangent is half the angle; the metric counts the angle as
    // mm at 100 mm.
    EXPECT_EQ(physical(i), i < 3 ? 2.0 : 1.0) << i;
    EXPECT_EQ(metric(i), i < 3 ? 200.0 : 1.0) << i;
  }
}

TEST(ParameterLayoutTest, AgreesWithTheProblemsLabels) {
  std::mt19937_64 rng(2);
  const Scenario s = RandomScenario(&rng);
  const Session session = MakeGeneralSession(s, GeneralMotionOptions(), &rng);
  CalibrationProblem problem(session, TruthParameters(s), ProblemOptions::WithNoiseOf(session));
  const ParameterLayout layout = problem.layout();
  EXPECT_EQ(layout.size(), problem.num_tangent());
  EXPECT_EQ(problem.labels()[ParameterLayout::kRotation], "rot_x");
  EXPECT_EQ(problem.labels()[ParameterLayout::kPosition], "p_x");
  EXPECT_EQ(problem.labels()[layout.Offset(0)], s.tools[0].name + ".x");
}

TEST(JointEstimatorStagesTest, PrepareRefusesAnEmptySessionAndAMismatchedStart) {
  std::mt19937_64 rng(3);
  const Scenario s = RandomScenario(&rng);
  Session session = MakeGeneralSession(s, GeneralMotionOptions(), &rng);
  JointEstimatorOptions given;
  given.initialization = Initialization::kGiven;
  given.initial = TruthParameters(s);
  given.initial->tcp_in_flange.push_back(Eigen::Vector3d::Zero());
  const StatusOr<JointState> mismatched = PrepareJoint(session, given);
  ASSERT_FALSE(mismatched.ok());
  EXPECT_EQ(mismatched.status().code(), StatusCode::kInvalidInput);
  EXPECT_TRUE(Contains(mismatched.status().message(), "2 tool offsets for a session of 1 tools"))
      << mismatched.status().message();

  session.observations.clear();
  const StatusOr<JointState> empty = PrepareJoint(session, JointEstimatorOptions());
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.status().code(), StatusCode::kUnobservable);
}

TEST(JointEstimatorStagesTest, NoiseScaleFromTheResiduals) {
  std::mt19937_64 rng(4);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.poses = 60;
  g.sigma = Eigen::Vector3d::Constant(0.02);
  g.write_sigma = false;
  const Session session = MakeGeneralSession(s, g, &rng);
  const JointEstimatorOptions options;
  StatusOr<JointState> state = PrepareJoint(session, options);
  ASSERT_TRUE(state.ok()) << state.status().message();
  EXPECT_FALSE(state->estimate.sigma_known);
  ASSERT_TRUE(InitializeJoint(session, options, &*state).ok());
  ASSERT_TRUE(EstimateNoiseScale(session, options, &*state).ok());
  // 180 residual components: the MAD's relative standard error is about
  // 1.17 / sqrt(180) = 0.087, and the fit takes 9 of 180 dof (2.5%); within
  // 3 standard errors plus that.
  EXPECT_NEAR(state->problem.sigma_tcp.x(), 0.02, 0.02 * (3 * 0.087 + 0.025));
  EXPECT_EQ(state->problem.sigma_tcp.x(), state->problem.sigma_tcp.z());
}

TEST(JointEstimatorStagesTest, FitInliersDropsTheGrossPointsOnly) {
  std::mt19937_64 rng(5);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.poses = 30;
  Session session = MakeGeneralSession(s, g, &rng);
  // Off by 0.85 mm at sigma 0.01 mm: 85 sigma, far past the 1e-3 quantile.
  for (int i : {3, 17}) *session.observations[i].tcp_in_sensor += Eigen::Vector3d(0.5, -0.3, 0.6);
  const JointEstimatorOptions options;
  StatusOr<JointState> state = PrepareJoint(session, options);
  ASSERT_TRUE(state.ok()) << state.status().message();
  ASSERT_TRUE(InitializeJoint(session, options, &*state).ok());
  ASSERT_TRUE(FitInliers(session, options, &*state).ok());
  EXPECT_EQ(state->estimate.outliers, (std::vector<int>{3, 17}));
  for (size_t i = 0; i < session.observations.size(); ++i)
    EXPECT_EQ(state->drop_point[i], i == 3 || i == 17) << i;
  ASSERT_NE(state->fit, nullptr);
  int active = 0;
  for (const CalibrationProblem::Block& b : state->fit->blocks()) active += b.active;
  EXPECT_EQ(active, 28);
  EXPECT_EQ(state->fit->blocks().size(), 30u);
}

TEST(CalibrationProblemTest, SetLossAndSetOutliersMatchAFreshProblem) {
  std::mt19937_64 rng(6);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.poses = 30;
  const Session session = MakeGeneralSession(s, g, &rng);
  ProblemOptions robust = ProblemOptions::WithNoiseOf(session);
  robust.loss = LossType::kHuber;
  CalibrationProblem reused(session, TruthParameters(s), robust);
  std::vector<bool> drop_point(30, false);
  drop_point[3] = drop_point[17] = true;
  reused.SetLoss(LossType::kNone, 2.0);
  reused.SetOutliers(drop_point, {});
  ProblemOptions inliers = ProblemOptions::WithNoiseOf(session);
  inliers.drop_point = drop_point;
  CalibrationProblem fresh(session, TruthParameters(s), inliers);

  int reused_rows = 0, fresh_rows = 0;
  const StatusOr<Eigen::MatrixXd> a = reused.Information(&reused_rows);
  const StatusOr<Eigen::MatrixXd> b = fresh.Information(&fresh_rows);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(reused_rows, 28 * 3);
  EXPECT_EQ(fresh_rows, 28 * 3);
  EXPECT_LT((*a - *b).norm(), 1e-12 * b->norm());
  EXPECT_EQ(reused.labels(), fresh.labels());
  // Without the loss the cost is 1/2 |r|^2 of the inliers: the same.
  double reused_cost = 0.0, fresh_cost = 0.0;
  reused.problem().Evaluate(ceres::Problem::EvaluateOptions(), &reused_cost, nullptr, nullptr,
                            nullptr);
  fresh.problem().Evaluate(ceres::Problem::EvaluateOptions(), &fresh_cost, nullptr, nullptr,
                           nullptr);
  EXPECT_DOUBLE_EQ(reused_cost, fresh_cost);

  // Put back, every block is in again.
  reused.SetOutliers({}, {});
  ASSERT_TRUE(reused.Information(&reused_rows).ok());
  EXPECT_EQ(reused_rows, 30 * 3);
}

}  // namespace
}  // namespace beamcal
