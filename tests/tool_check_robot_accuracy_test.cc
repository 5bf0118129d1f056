// Monte Carlo of `beamcal check` with robot pose noise (issue 17; ctest
// label "accuracy").
//
// The robot reaches each logged pose to 0.02 mm and 0.005 deg per axis (the
// issue's cell); the paper tool is 416 mm long, so the rotation noise alone
// moves the TCP by 0.036 mm across the tool, beside a sensor sigma of
// 0.01 mm. Each trial calibrates the cell afresh with that robot (12 general
// poses, robot noise declared, the joint estimate), plans the check, and
// locates each planned pose twice while the robot stays (one reached pose,
// one robot error: a stay of two). The tool is unchanged.
//
// Bounds. The shift test flags at rate alpha = 0.01 if the model is right;
// over n = 3000 checks its standard error is sqrt(alpha (1 - alpha) / n) =
// 0.0018, and the gate is 3 standard errors. The check's rate sits a few
// tenths of a point over alpha with an exact robot too (0.0125 in
// tool_check_accuracy_test: the sequential choice of fit and a stored
// covariance that is the Cramer-Rao bound at its estimate); 3 rather than 2
// standard errors leaves room for that. The NEES of the shift (the test's
// own chi-square, as the true shift is 0) has mean 3 with a standard error
// of sqrt(6 / n) = 0.045, 1.5% of 3: the 15% gate is 10 standard errors.
// Without the robot declared the TCP's noise per axis is about
// sqrt(0.01^2 + 0.02^2 + 0.036^2) = 0.042 mm where the check assumes 0.01
// (and the mean of a stay halves only the sensor's share): the chi-square is
// inflated several times over wherever the stored covariance does not
// dominate. The gate asks for at least 20 alpha (0.2) flagged or refused,
// far from alpha and below what is measured (printed, 0.32). The check's
// residuals then have a chi-square of 15 dof (6 locates, one tool) inflated
// by up to (0.042 / 0.01)^2 = 18 across the stays: the misfit warning
// (p < 1e-3, chi2 > 37.7) should come on nearly every check; the gate is 90%.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "estimator/joint_estimator.h"
#include "estimator/tool_check.h"
#include "motions/check_plan.h"
#include "sim/scenario.h"
#include "sim/synthetic.h"
#include "tests/check_util.h"

namespace beamcal {
namespace {

constexpr double kSigma = 0.01;  // mm per located coordinate, calibration and check.
const RobotNoise kRobot{0.02, 0.005};

CalibratedCell Calibrate(std::mt19937_64* rng) { return CalibratePaperCell(kSigma, kRobot, rng); }

// Each target located `repeats` times at one reached pose (ReachedPose, as
// sim/synthetic.h's sessions), the commanded pose logged; robot declared.
Session CheckSession(const Scenario& truth, const std::vector<CheckTarget>& targets, int repeats,
                     std::mt19937_64* rng) {
  Session session = truth.SessionSkeleton();
  session.truth.reset();
  session.sensor.sigma_tcp_xyz = Eigen::Vector3d::Constant(kSigma);
  session.robot = kRobot;
  std::normal_distribution<double> n(0.0, 1.0);
  for (const CheckTarget& t : targets) {
    const Pose reached = ReachedPose(t.base_from_flange, kRobot, [&] { return n(*rng); });
    for (int k = 0; k < repeats; ++k) {
      Observation o = PointObservation(truth, reached, t.stage + "-" + std::to_string(k),
                                       Eigen::Vector3d::Constant(kSigma), rng);
      o.base_from_flange = t.base_from_flange;
      session.observations.push_back(o);
    }
  }
  return session;
}

TEST(ToolCheckRobotAccuracyTest, DeclaredRobotNoiseFlagsAtAlphaAndUndeclaredDoesNot) {
  std::mt19937_64 rng(17);
  const int trials = 3000;
  ToolCheckOptions options;
  CheckPlanOptions plan_options;
  plan_options.sigma_tcp = Eigen::Vector3d::Constant(kSigma);
  int changed = 0, sensor_moved = 0, undeclared_changed = 0, undeclared_refused = 0;
  int misfit = 0, undeclared_misfit = 0;  // Checks with the misfit warning.
  double nees = 0.0;
  for (int i = 0; i < trials; ++i) {
    const CalibratedCell cell = Calibrate(&rng);
    const StatusOr<CheckPlan> plan = PlanCheck(cell.calibration, plan_options);
    ASSERT_TRUE(plan.ok()) << plan.status().message();
    Session check = CheckSession(cell.truth, plan->targets, 2, &rng);
    const StatusOr<ToolCheckReport> report = CheckTools(cell.calibration, check, options);
    ASSERT_TRUE(report.ok()) << report.status().message();
    const ToolShiftResult& t = report->tools[0];
    changed += t.p_value < options.alpha;
    sensor_moved += report->sensor.verdict == "moved";
    nees += t.shift_mm.dot(t.covariance.ldlt().solve(t.shift_mm));
    misfit += !report->warnings.empty();
    // The same locates, the robot's noise left out of the session.
    check.robot.reset();
    const StatusOr<ToolCheckReport> blind = CheckTools(cell.calibration, check, options);
    if (!blind.ok()) {
      ++undeclared_refused;
      continue;
    }
    undeclared_changed += blind->tools[0].p_value < options.alpha;
    undeclared_misfit += !blind->warnings.empty();
  }
  const double rate = double(changed) / trials;
  const double se = std::sqrt(options.alpha * (1.0 - options.alpha) / trials);
  const double sensor_rate = double(sensor_moved) / trials;
  nees /= trials;
  const double blind_rate = double(undeclared_changed + undeclared_refused) / trials;
  std::printf(
      "robot declared: tool changed %.4f, sensor moved %.4f (alpha %.2f, se %.4f), shift NEES "
      "%.3f (dof 3), misfit warned %.4f; undeclared: changed %.4f, refused %.4f, misfit warned "
      "%.4f\n",
      rate, sensor_rate, options.alpha, se, nees, double(misfit) / trials,
      double(undeclared_changed) / trials, double(undeclared_refused) / trials,
      double(undeclared_misfit) / trials);
  EXPECT_NEAR(rate, options.alpha, 3.0 * se);
  EXPECT_NEAR(sensor_rate, options.alpha, 3.0 * se);
  EXPECT_NEAR(nees, 3.0, 0.15 * 3.0);
  EXPECT_GT(blind_rate, 20.0 * options.alpha);
  // The misfit warning (p < 1e-3): at its level with the robot declared
  // (within 3 standard errors, sqrt(1e-3 / n) = 0.00058), and on nearly every
  // check without it.
  EXPECT_LT(double(misfit) / trials, 1e-3 + 3.0 * std::sqrt(1e-3 / trials));
  EXPECT_GT(double(undeclared_misfit) / trials, 0.9);
}

// The check plan with the robot's noise (CheckPlanOptions::robot) predicts
// the power the check has on a noisy robot: over 400 checks per shift size
// (a random direction each, one locate per target), the detected fraction
// is the mean predicted power within 0.05 (2.2 standard errors at a power
// of 0.5, sqrt(0.25 / 400) = 0.025, and more elsewhere), as
// ToolCheckAccuracyTest.PowerMatchesThePlansPrediction for an exact robot.
// The plan that takes the robot as exact promises more than the check
// gives: its power is printed beside.
TEST(ToolCheckRobotAccuracyTest, PowerWithRobotNoiseMatchesThePlansPrediction) {
  std::mt19937_64 rng(1717);
  const int trials = 400;
  ToolCheckOptions options;
  CheckPlanOptions plan_options;
  plan_options.sigma_tcp = Eigen::Vector3d::Constant(kSigma);
  plan_options.separate_sensor = false;
  plan_options.robot = kRobot;
  CheckPlanOptions exact_options = plan_options;
  exact_options.robot.reset();
  std::normal_distribution<double> n(0.0, 1.0);
  for (const double size : {0.05, 0.1, 0.2}) {
    int detected = 0;
    double predicted = 0.0, exact_predicted = 0.0;
    for (int i = 0; i < trials; ++i) {
      CalibratedCell cell = Calibrate(&rng);
      const StatusOr<CheckPlan> plan = PlanCheck(cell.calibration, plan_options);
      const StatusOr<CheckPlan> exact = PlanCheck(cell.calibration, exact_options);
      ASSERT_TRUE(plan.ok() && exact.ok());
      const Eigen::Vector3d shift = size * Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
      predicted += plan->prediction.Power(0, shift, options.alpha);
      exact_predicted += exact->prediction.Power(0, shift, options.alpha);
      cell.truth.tools[0].tcp_in_flange += shift;
      const StatusOr<ToolCheckReport> report =
          CheckTools(cell.calibration, CheckSession(cell.truth, plan->targets, 1, &rng), options);
      ASSERT_TRUE(report.ok()) << report.status().message();
      detected += report->tools[0].p_value < options.alpha;
    }
    const double observed = double(detected) / trials;
    predicted /= trials;
    exact_predicted /= trials;
    std::printf("shift %.2f mm: detected %.3f, predicted %.3f (robot as exact: %.3f)\n", size,
                observed, predicted, exact_predicted);
    EXPECT_NEAR(observed, predicted, 0.05) << size << " mm";
  }
}

}  // namespace
}  // namespace beamcal
