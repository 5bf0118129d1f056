// Monte Carlo gates of `beamcal check` (issue 14; ctest label "accuracy").
//
// Each trial calibrates a cell afresh (12 general poses, sigma 0.01 mm per
// located coordinate, the joint estimate), plans the check from that stored
// calibration (motions/check_plan.h), simulates the check's located TCPs on
// the true cell plus the shifts, and checks it in-process. A fresh
// calibration per trial makes the stored error part of the randomness, as it
// is for a user: the test's false-alarm rate is then alpha if the prior's
// covariance is honest.
//
// Tolerances: a rate from n Bernoulli trials with probability p has standard
// error sqrt(p (1 - p) / n); the gates are 2 standard errors (the
// false-alarm rate, the update) and 5 points (power against the prediction;
// 500 checks give a standard error of at most 2.2 points).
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

CalibratedCell Calibrate(std::mt19937_64* rng) {
  return CalibratePaperCell(kSigma, RobotNoise(), rng);
}

// The check session: the plan's targets located on the true cell with the
// tool shifted by d (in {F}) and the sensor moved by sensor_shift (in {B}).
Session CheckSession(const Scenario& truth, const std::vector<CheckTarget>& targets,
                     const Eigen::Vector3d& tool_shift, const Eigen::Vector3d& sensor_shift,
                     std::mt19937_64* rng) {
  Scenario now = truth;
  now.tools[0].tcp_in_flange += tool_shift;
  now.base_from_sensor.translation += sensor_shift;
  Session session = now.SessionSkeleton();
  session.truth.reset();
  session.sensor.sigma_tcp_xyz = Eigen::Vector3d::Constant(kSigma);
  for (const CheckTarget& t : targets)
    session.observations.push_back(
        PointObservation(now, t.base_from_flange, t.stage, Eigen::Vector3d::Constant(kSigma), rng));
  return session;
}

Eigen::Vector3d RandomDirection(std::mt19937_64* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Vector3d(n(*rng), n(*rng), n(*rng)).normalized();
}

CheckPlanOptions PlanOptions(bool separate_sensor) {
  CheckPlanOptions o;
  o.sigma_tcp = Eigen::Vector3d::Constant(kSigma);
  o.separate_sensor = separate_sensor;
  return o;
}

double StandardError(double p, int n) { return std::sqrt(p * (1.0 - p) / n); }

TEST(ToolCheckAccuracyTest, NoChangeFlagsAtRateAlpha) {
  std::mt19937_64 rng(14);
  const int trials = 2000;
  int tool_changed = 0, sensor_moved = 0, sensor_tested = 0;
  ToolCheckOptions options;
  for (int i = 0; i < trials; ++i) {
    const CalibratedCell cell = Calibrate(&rng);
    const StatusOr<CheckPlan> plan = PlanCheck(cell.calibration, PlanOptions(true));
    ASSERT_TRUE(plan.ok()) << plan.status().message();
    const StatusOr<ToolCheckReport> report =
        CheckTools(cell.calibration,
                   CheckSession(cell.truth, plan->targets, Eigen::Vector3d::Zero(),
                                Eigen::Vector3d::Zero(), &rng),
                   options);
    ASSERT_TRUE(report.ok()) << report.status().message();
    tool_changed += report->tools[0].p_value < options.alpha;
    sensor_tested += report->sensor.tested;
    sensor_moved += report->sensor.verdict == "moved";
  }
  const double rate = double(tool_changed) / trials, se = StandardError(options.alpha, trials);
  const double sensor_rate = double(sensor_moved) / trials;
  std::printf("no change: tool changed %.4f, sensor moved %.4f (alpha %.2f, se %.4f)\n", rate,
              sensor_rate, options.alpha, se);
  EXPECT_EQ(sensor_tested, trials);
  EXPECT_NEAR(rate, options.alpha, 2.0 * se);
  EXPECT_NEAR(sensor_rate, options.alpha, 2.0 * se);
}

TEST(ToolCheckAccuracyTest, PowerMatchesThePlansPrediction) {
  std::mt19937_64 rng(1414);
  const int trials = 500;
  ToolCheckOptions options;
  std::FILE* csv = std::fopen("check_power.csv", "w");
  if (csv) std::fprintf(csv, "shift_mm,observed,predicted\n");
  for (const double size : {0.02, 0.03, 0.04, 0.05, 0.07, 0.1, 0.2, 0.5}) {
    int detected = 0;
    double predicted = 0.0;
    for (int i = 0; i < trials; ++i) {
      const CalibratedCell cell = Calibrate(&rng);
      // The shortest plan for the tool alone (one locate at sigma 0.01 mm).
      const StatusOr<CheckPlan> plan = PlanCheck(cell.calibration, PlanOptions(false));
      ASSERT_TRUE(plan.ok()) << plan.status().message();
      const Eigen::Vector3d shift = size * RandomDirection(&rng);
      predicted += plan->prediction.Power(0, shift, options.alpha);
      const StatusOr<ToolCheckReport> report = CheckTools(
          cell.calibration,
          CheckSession(cell.truth, plan->targets, shift, Eigen::Vector3d::Zero(), &rng), options);
      ASSERT_TRUE(report.ok()) << report.status().message();
      detected += report->tools[0].p_value < options.alpha;
    }
    const double observed = double(detected) / trials;
    predicted /= trials;
    std::printf("shift %.2f mm: detected %.3f, predicted %.3f\n", size, observed, predicted);
    if (csv) std::fprintf(csv, "%.3f,%.4f,%.4f\n", size, observed, predicted);
    EXPECT_NEAR(observed, predicted, 0.05) << size << " mm";
  }
  if (csv) std::fclose(csv);
}

TEST(ToolCheckAccuracyTest, TwoOrientationsAttributeTheShift) {
  std::mt19937_64 rng(141414);
  const int trials = 500;
  int right_tool = 0, right_sensor = 0;
  for (int i = 0; i < trials; ++i) {
    const CalibratedCell cell = Calibrate(&rng);
    const StatusOr<CheckPlan> plan = PlanCheck(cell.calibration, PlanOptions(true));
    ASSERT_TRUE(plan.ok()) << plan.status().message();
    const Eigen::Vector3d shift = 0.3 * RandomDirection(&rng);
    const StatusOr<ToolCheckReport> tool =
        CheckTools(cell.calibration,
                   CheckSession(cell.truth, plan->targets, shift, Eigen::Vector3d::Zero(), &rng));
    const StatusOr<ToolCheckReport> sensor =
        CheckTools(cell.calibration,
                   CheckSession(cell.truth, plan->targets, Eigen::Vector3d::Zero(), shift, &rng));
    ASSERT_TRUE(tool.ok() && sensor.ok());
    right_tool += tool->sensor.verdict == "unchanged" && tool->tools[0].verdict != "unchanged";
    right_sensor += sensor->sensor.verdict == "moved";
  }
  std::printf("0.3 mm shifts attributed rightly: tool %.3f, sensor %.3f\n",
              double(right_tool) / trials, double(right_sensor) / trials);
  EXPECT_GE(right_tool, 0.95 * trials);
  EXPECT_GE(right_sensor, 0.95 * trials);
}

// The gate above with exactly two flange orientations (the plan's first two
// targets: the tool upright, then tilted 20 deg about its TCP). They differ
// by a rotation about one axis a_B, and a sensor shift along a_B moves every
// located TCP as a tool shift along R_F^T a_B does (DESIGN.md, docs/CHECK.md):
// the sensor is tested in the two directions normal to a_B only. So a
// sensor shift is attributed rightly as far as its normal part shows: always
// when it is normal to a_B, and for a random direction unless it lies in the
// narrow cone about a_B where the normal part is within a few sigma of the
// tested directions (the gate, 95%, holds for all three).
TEST(ToolCheckAccuracyTest, ExactlyTwoOrientationsAttributeAllButTheAliasedDirection) {
  std::mt19937_64 rng(1414141);
  const int trials = 500;
  int right_tool = 0, right_sensor = 0, right_random_sensor = 0;
  for (int i = 0; i < trials; ++i) {
    const CalibratedCell cell = Calibrate(&rng);
    const StatusOr<CheckPlan> plan = PlanCheck(cell.calibration, PlanOptions(true));
    ASSERT_TRUE(plan.ok()) << plan.status().message();
    ASSERT_GE(plan->targets.size(), 2u);
    const std::vector<CheckTarget> two(plan->targets.begin(), plan->targets.begin() + 2);
    const Eigen::Vector3d axis = LogSO3(two[1].base_from_flange.RotationMatrix() *
                                        two[0].base_from_flange.RotationMatrix().transpose())
                                     .normalized();
    const Eigen::Vector3d tool_shift = 0.3 * RandomDirection(&rng);
    Eigen::Vector3d normal = RandomDirection(&rng);
    normal = 0.3 * (normal - normal.dot(axis) * axis).normalized();
    const Eigen::Vector3d random_shift = 0.3 * RandomDirection(&rng);
    const StatusOr<ToolCheckReport> tool = CheckTools(
        cell.calibration, CheckSession(cell.truth, two, tool_shift, Eigen::Vector3d::Zero(), &rng));
    const StatusOr<ToolCheckReport> sensor = CheckTools(
        cell.calibration, CheckSession(cell.truth, two, Eigen::Vector3d::Zero(), normal, &rng));
    const StatusOr<ToolCheckReport> random_sensor =
        CheckTools(cell.calibration,
                   CheckSession(cell.truth, two, Eigen::Vector3d::Zero(), random_shift, &rng));
    ASSERT_TRUE(tool.ok() && sensor.ok() && random_sensor.ok());
    ASSERT_EQ(tool->sensor.dof, 2);
    right_tool += tool->sensor.verdict == "unchanged" && tool->tools[0].verdict != "unchanged";
    right_sensor += sensor->sensor.verdict == "moved";
    right_random_sensor += random_sensor->sensor.verdict == "moved";
  }
  std::printf(
      "two orientations, 0.3 mm shifts attributed rightly: tool %.3f, sensor normal to the "
      "rotation axis %.3f, sensor in a random direction %.3f\n",
      double(right_tool) / trials, double(right_sensor) / trials,
      double(right_random_sensor) / trials);
  EXPECT_GE(right_tool, 0.95 * trials);
  EXPECT_GE(right_sensor, 0.95 * trials);
  EXPECT_GE(right_random_sensor, 0.95 * trials);
}

TEST(ToolCheckAccuracyTest, UpdateThenCheckIsUnchangedAtTheExpectedRate) {
  std::mt19937_64 rng(14141414);
  const int trials = 1000;
  int unchanged = 0;
  ToolCheckOptions options;
  for (int i = 0; i < trials; ++i) {
    const CalibratedCell cell = Calibrate(&rng);
    const StatusOr<CheckPlan> plan = PlanCheck(cell.calibration, PlanOptions(true));
    ASSERT_TRUE(plan.ok());
    const Eigen::Vector3d shift = 0.3 * RandomDirection(&rng);
    const StatusOr<ToolCheckReport> first = CheckTools(
        cell.calibration,
        CheckSession(cell.truth, plan->targets, shift, Eigen::Vector3d::Zero(), &rng), options);
    ASSERT_TRUE(first.ok());
    const StatusOr<ToolCheckReport> second = CheckTools(
        first->updated,
        CheckSession(cell.truth, plan->targets, shift, Eigen::Vector3d::Zero(), &rng), options);
    ASSERT_TRUE(second.ok()) << second.status().message();
    unchanged += second->tools[0].p_value >= options.alpha;
  }
  const double rate = double(unchanged) / trials;
  std::printf("after --update: unchanged %.4f (expected %.2f, se %.4f)\n", rate,
              1.0 - options.alpha, StandardError(options.alpha, trials));
  EXPECT_NEAR(rate, 1.0 - options.alpha, 2.0 * StandardError(options.alpha, trials));
}

}  // namespace
}  // namespace beamcal
