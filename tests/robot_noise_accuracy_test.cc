// Monte Carlo accuracy of the joint estimate with robot pose noise declared
// (ctest label "accuracy"; issue 17).
//
// Each session: 12 general motions, sigma_tcp 0.01 mm per axis, the robot at
// 0.02 mm and 0.005 deg per axis (the cell): the robot's terms are
// 2 and 2.6 times the sensor's at a 300 mm tool, so a covariance without them
// would be 3 times too small in sigma.
// Efficiency: for an efficient estimator E|dt|^2 = trace(CRLB_t) with the
// total noise, so the mean over sessions of |dt|^2 / trace(CRLB_t) is 1. Per
// session that ratio has a relative spread of about sqrt(2/3) = 0.82 (a
// 3-dof chi-square, near-isotropic); over 1000 sessions the mean has a
// standard error of 0.82 / sqrt(1000) = 2.6%, so the 5% goal is 1.9
// standard errors.
// Consistency: the NEES of the 9 unknowns with the reported covariance is
// chi-square with 9 dof if that covariance is truthful; its mean over 1000
// sessions has a standard error of sqrt(18 / 1000) = 0.13, 1.5% of 9, far
// inside the 15% tolerance.
#include <gtest/gtest.h>

#include <random>

#include "bench/simulation.h"
#include "estimator/covariance.h"
#include "estimator/estimate.h"
#include "estimator/joint_estimator.h"
#include "sim/scenario.h"
#include "tests/accuracy_util.h"
#include "tests/synthetic.h"

namespace beamcal {
namespace {

TEST(RobotNoiseAccuracyTest, DeclaredRobotNoiseIsEfficientAndConsistent) {
  constexpr int kTrials = 1000;
  const Accuracy a = MonteCarlo(kTrials, 1701, [](Scenario* s, std::mt19937_64* rng) {
    GeneralMotionOptions g;
    g.robot = RobotNoise{0.02, 0.005};
    return MakeGeneralSession(*s, g, rng);
  });
  std::printf(
      "robot noise: %d sessions, tool RMSE %.5f mm, bound %.5f mm, mean |dt|^2/CRLB %.4f, "
      "mean NEES %.3f (9 dof)\n",
      a.sessions, a.rmse_mm, a.bound_rmse_mm, a.mean_ratio_to_bound, a.mean_nees);
  RecordProperty("mean_ratio_to_bound", std::to_string(a.mean_ratio_to_bound));
  RecordProperty("mean_nees", std::to_string(a.mean_nees));
  EXPECT_EQ(a.sessions, kTrials);
  EXPECT_NEAR(a.mean_ratio_to_bound, 1.0, 0.05);
  EXPECT_NEAR(a.mean_nees, 9.0, 0.15 * 9.0);
}

// The same with the raw edges (joint-edges): the paper's procedure on
// random cells, the robot at 0.02 mm and 0.005 deg, sigma_edge 0.01 mm. The
// edges of one locate share its pose's error (whitened together); the bound
// is each session's at its truth with the robot's noise. Standard errors as
// above (the NEES's dof are those of the 9 unknowns).
TEST(RobotNoiseAccuracyTest, DeclaredRobotNoiseWithEdgesIsEfficientAndConsistent) {
  constexpr int kTrials = 1000;
  double ratio = 0.0, nees = 0.0, sum_sq = 0.0, sum_bound = 0.0;
  int sessions = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    SimulationOptions o;
    o.scenario = "random";
    o.seed = 5000 + trial;
    o.cell.robot_repeatability_mm = 0.02;
    o.cell.robot_repeatability_deg = 0.005;
    const StatusOr<SimulationRun> run = Simulate(o);
    ASSERT_TRUE(run.ok() && run->procedure.status.ok());
    const Session& session = run->trial.session;
    const CalibrationParameters truth = TruthOf(session);
    JointEstimatorOptions edges;
    edges.measurements = MeasurementKind::kEdges;
    JointEstimate details;
    const StatusOr<CalibrationResult> r = EstimateJoint(session, edges, &details);
    EXPECT_TRUE(r.ok()) << "trial " << trial << ": " << r.status().message();
    if (!r.ok()) continue;
    ProblemOptions problem = ProblemOptions::WithNoiseOf(session);
    problem.measurements = MeasurementKind::kEdges;
    const StatusOr<CramerRaoBound> bound = ComputeCramerRaoBound(session, truth, problem);
    ASSERT_TRUE(bound.ok());
    const Eigen::Vector3d dt = details.parameters.tcp_in_flange[0] - truth.tcp_in_flange[0];
    const double bound_trace = bound->ToolCovariance(session.tools[0].name).trace();
    ratio += dt.squaredNorm() / bound_trace;
    sum_sq += dt.squaredNorm();
    sum_bound += bound_trace;
    Eigen::Matrix<double, 9, 1> e;
    e << LogSO3(details.parameters.base_from_sensor.RotationMatrix() *
                truth.base_from_sensor.RotationMatrix().transpose()),
        details.parameters.base_from_sensor.translation - truth.base_from_sensor.translation, dt;
    const double session_nees = e.dot(details.covariance.topLeftCorner<9, 9>().ldlt().solve(e));
    nees += session_nees;
    ++sessions;
  }
  ratio /= sessions;
  nees /= sessions;
  std::printf(
      "robot noise, edges: %d sessions, tool RMSE %.5f mm, bound %.5f mm, mean |dt|^2/CRLB "
      "%.4f, mean NEES %.3f (9 dof)\n",
      sessions, std::sqrt(sum_sq / sessions), std::sqrt(sum_bound / sessions), ratio, nees);
  EXPECT_EQ(sessions, kTrials);
  EXPECT_NEAR(ratio, 1.0, 0.05);
  EXPECT_NEAR(nees, 9.0, 0.15 * 9.0);
}

// The predicted precision of the paper's plan on the paper's cell with the
// robot at 0.02 mm and 0.005 deg (the Cramer-Rao bound of its nominal run,
// exact moves, robot noise declared) against the spread of the estimate over
// 300 runs whose robot and sensor are noisy. The RMSE of 300 3-dof errors
// has a relative standard error of about 1 / sqrt(2 * 3 * 300) = 2.4%, so 15%
// is six of them.
TEST(RobotNoiseAccuracyTest, PredictedPrecisionOfAPlanMatchesItsMonteCarloSpread) {
  SimulationOptions o;
  o.scenario = "paper";
  o.sigma_edge = 0.01;
  o.procedure.plan = PlanKind::kPaper;
  o.cell.robot_repeatability_mm = 0.02;
  o.cell.robot_repeatability_deg = 0.005;
  SimulationOptions nominal = o;
  nominal.noise_free = true;
  const StatusOr<SimulationRun> run = Simulate(nominal);
  ASSERT_TRUE(run.ok() && run->procedure.status.ok());
  const Session& s = run->trial.session;
  ASSERT_TRUE(s.robot.has_value());
  const StatusOr<CramerRaoBound> bound =
      ComputeCramerRaoBound(s, TruthOf(s), ProblemOptions::WithNoiseOf(s));
  ASSERT_TRUE(bound.ok());
  const double predicted = bound->ToolRmse(s.tools[0].name);
  double sum_sq = 0.0;
  int n = 0;
  for (int trial = 0; trial < 300; ++trial) {
    o.seed = 100000 + trial;
    const StatusOr<SimulationRun> noisy = Simulate(o);
    ASSERT_TRUE(noisy.ok() && noisy->procedure.status.ok());
    const StatusOr<CalibrationResult> r = Estimate(noisy->trial.session, EstimateOptions());
    ASSERT_TRUE(r.ok()) << r.status().message();
    sum_sq += r->truth_error->tool_offset_mm[0].second.squaredNorm();
    ++n;
  }
  const double observed = std::sqrt(sum_sq / n);
  std::printf(
      "paper plan with robot noise: predicted tool RMSE %.5f mm, Monte Carlo %.5f mm "
      "(ratio %.3f)\n",
      predicted, observed, observed / predicted);
  EXPECT_NEAR(observed / predicted, 1.0, 0.15);
}

}  // namespace
}  // namespace beamcal
