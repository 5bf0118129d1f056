// The fixed-beam planner (motions/fixed_beam_plan.h): the information of a
// pass, the predicted cycle time, the offline plan against the Cramer-Rao
// bound of its own session, and the adaptive run recovering a noise-free
// cell exactly.
#include "motions/fixed_beam_plan.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "estimator/covariance.h"
#include "motions/fixed_beam_run.h"
#include "sim/fixed_beam_cell.h"
#include "sim/scenario.h"

namespace beamcal {
namespace {

// The fork of ForkScenario, declaring sigma_edge 0.01 mm (what the planner
// plans for), its cell without noise.
Scenario Fork() { return ForkScenario(ForkGeometry()); }

std::unique_ptr<FixedBeamCell> QuietCell(const Scenario& s, std::mt19937_64* rng,
                                         double latency_ms = 0.0) {
  FixedBeamCellOptions options;
  options.latency_ms = latency_ms;
  StatusOr<std::unique_ptr<FixedBeamCell>> cell = FixedBeamCell::Create(s, options, rng);
  EXPECT_TRUE(cell.ok()) << cell.status().message();
  return std::move(*cell);
}

Session EmptyLog(const Scenario& s) {
  Session log = s.SessionSkeleton();
  log.observations.clear();
  return log;
}

// The nominal values a real cell would start from: the sensor 1.5 mm and
// 0.5 deg off, the tool 1 mm off.
Scenario Nominal(const Scenario& truth) {
  Scenario nominal = truth;
  nominal.base_from_sensor.translation += Eigen::Vector3d(1.0, -1.5, 0.5);
  nominal.base_from_sensor.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(
                                          0.5 * kDegToRad, Eigen::Vector3d(1, 1, 0).normalized())) *
                                      nominal.base_from_sensor.rotation;
  nominal.tools[0].tcp_in_flange += Eigen::Vector3d(-1.0, 0.5, 1.0);
  return nominal;
}

TEST(FixedBeamPlanTest, APassThatMeetsNoBeamAddsNothing) {
  const Scenario s = Fork();
  FixedBeamPlanOptions options;
  StatusOr<std::vector<PlannedPass>> seed = FixedBeamSeedPasses(options, s);
  ASSERT_TRUE(seed.ok()) << seed.status().message();
  // The first crossing lifted 100 mm: the capsule passes far above the beams.
  PlannedPass above = seed->front();
  above.from.translation.z() += 100.0;
  above.to.translation.z() += 100.0;
  std::vector<PlannedPass> passes = {above, seed->front()};
  StatusOr<std::vector<Eigen::MatrixXd>> information = PassInformation(passes, s, false);
  ASSERT_TRUE(information.ok()) << information.status().message();
  ASSERT_EQ(information->size(), 2u);
  EXPECT_TRUE((*information)[0].isZero(0.0));
  EXPECT_GT((*information)[1].trace(), 0.0);
  // Sensor rotation, position, tool offset.
  EXPECT_EQ((*information)[1].rows(), 9);
}

// A tool 5 mm off its nominal offset across the shank: the nominal tip pass
// runs the shank beside the fork's crossing and meets no beam; re-aimed
// from the seed's crossings it starts with both beams blocked and ends
// with both clear.
TEST(FixedBeamPlanTest, TipPassIsReaimedAtTheCrossingsLine) {
  const Scenario truth = Fork();
  Scenario nominal = truth;
  nominal.tools[0].tcp_in_flange += Eigen::Vector3d(5.0, 0.0, 0.0);
  StatusOr<std::vector<PlannedPass>> seed = FixedBeamSeedPasses(FixedBeamPlanOptions(), nominal);
  ASSERT_TRUE(seed.ok()) << seed.status().message();
  ASSERT_EQ(seed->back().stage, "tip");
  std::mt19937_64 rng(7);
  std::unique_ptr<FixedBeamCell> cell = QuietCell(truth, &rng);
  Session log = EmptyLog(truth);
  ASSERT_TRUE(
      RunPasses(std::vector<PlannedPass>(seed->begin(), seed->end() - 1), "pin", cell.get(), &log)
          .ok());
  StatusOr<std::vector<Edge>> nominal_tip =
      cell->Pass(seed->back().from, seed->back().to, seed->back().speed_mm_s);
  ASSERT_TRUE(nominal_tip.ok());
  EXPECT_TRUE(nominal_tip->empty());  // The shank passed beside both beams.
  const PlannedPass aimed = AimTipPass(log, seed->back());
  StatusOr<std::vector<Edge>> edges = cell->Pass(aimed.from, aimed.to, aimed.speed_mm_s);
  ASSERT_TRUE(edges.ok());
  ASSERT_EQ(edges->size(), 2u);
  EXPECT_FALSE((*edges)[0].blocked);
  EXPECT_FALSE((*edges)[1].blocked);
  EXPECT_NE((*edges)[0].beam, (*edges)[1].beam);
  // Same orientation and length as planned.
  EXPECT_LT(RotationErrorDeg(aimed.from.rotation, seed->back().from.rotation), 1e-12);
  EXPECT_NEAR((aimed.to.translation - aimed.from.translation).norm(),
              (seed->back().to.translation - seed->back().from.translation).norm(), 1e-9);
}

// Two passes of 50 mm at 100 mm/s with 0.2 s settle each, and the approach
// between them at 250 mm/s: 2 (0.2 + 0.5) s + d / 250.
TEST(FixedBeamPlanTest, CycleTimeIsTheCellsAccounting) {
  const Scenario s = Fork();
  FixedBeamPlanOptions options;
  StatusOr<std::vector<PlannedPass>> seed = FixedBeamSeedPasses(options, s);
  ASSERT_TRUE(seed.ok());
  const std::vector<PlannedPass> two = {(*seed)[0], (*seed)[1]};
  const double d = (two[1].from.translation - two[0].to.translation).norm();
  EXPECT_NEAR((two[0].to.translation - two[0].from.translation).norm(), 50.0, 1e-9);
  EXPECT_NEAR(PredictedCycleSeconds(two, options.timing), 1.4 + d / 250.0, 1e-12);
  std::mt19937_64 rng(1);
  std::unique_ptr<FixedBeamCell> cell = QuietCell(s, &rng);
  Session log = EmptyLog(s);
  ASSERT_TRUE(RunPasses(two, "pin", cell.get(), &log).ok());
  EXPECT_NEAR(cell->ElapsedSeconds(), 1.4 + d / 250.0, 1e-12);
}

// On this fork the seed alone predicts 0.05 mm; a target of 0.02 mm makes
// the greedy choice add passes.
FixedBeamPlanOptions Tight() {
  FixedBeamPlanOptions options;
  options.target_mm = 0.02;
  return options;
}

// The plan's prediction is the Cramer-Rao bound of the session its passes
// give (the estimator's covariance code at the truth), and it reaches the
// aim with fewer passes than the standard pattern's 36.
TEST(FixedBeamPlanTest, PlanPredictsItsSessionsBound) {
  const Scenario s = Fork();
  const FixedBeamPlanOptions options = Tight();
  const StatusOr<FixedBeamPlan> plan = PlanFixedBeam(options, s);
  ASSERT_TRUE(plan.ok()) << plan.status().message();
  EXPECT_TRUE(plan->reaches_target);
  EXPECT_LE(plan->predicted.tool_p95_mm, 0.85 * 0.02);
  EXPECT_LT(plan->passes.size(), 36u);
  EXPECT_GT(plan->passes.size(), static_cast<size_t>(plan->seed_passes));
  std::mt19937_64 rng(2);
  std::unique_ptr<FixedBeamCell> cell = QuietCell(s, &rng);
  Session log = EmptyLog(s);
  ASSERT_TRUE(RunPasses(plan->passes, "pin", cell.get(), &log).ok());
  EXPECT_NEAR(cell->ElapsedSeconds(), plan->predicted_cycle_time_s, 1e-9);
  ProblemOptions bound_options = ProblemOptions::WithNoiseOf(log);
  bound_options.measurements = MeasurementKind::kEdges;
  const StatusOr<CramerRaoBound> bound =
      ComputeCramerRaoBound(log, NominalParameters(s), bound_options);
  ASSERT_TRUE(bound.ok()) << bound.status().message();
  const Eigen::Matrix3d tool = bound->ToolCovariance("pin");
  EXPECT_LT((tool - plan->predicted.tool_covariance).norm(), 1e-9 * tool.norm());
}

// Noise-free edges from a cell known only to 1.5 mm and 0.5 deg: the
// adaptive run recovers sensor frame and TCP exactly (the solver's
// tolerance), with fewer passes than the standard pattern.
TEST(FixedBeamPlanTest, NoiseFreeAdaptiveRunRecoversTheTruth) {
  const Scenario truth = Fork();
  std::mt19937_64 rng(3);
  std::unique_ptr<FixedBeamCell> cell = QuietCell(truth, &rng);
  Session log = EmptyLog(truth);
  int calls = 0;
  const StatusOr<FixedBeamPlanRun> run =
      RunFixedBeamPlan(Tight(), Nominal(truth), cell.get(), &log, [&](const Session&) {
        ++calls;
        return Status::Ok();
      });
  ASSERT_TRUE(run.ok()) << run.status().message();
  EXPECT_TRUE(run->reached);
  EXPECT_LE(run->predicted_p95_mm, 0.02);
  EXPECT_LT(run->passes, 36);
  EXPECT_EQ(calls, run->passes);
  EXPECT_GE(run->rounds.size(), 2u);
  EXPECT_NEAR(run->cycle_time_s, cell->ElapsedSeconds(), 1e-12);
  EXPECT_LT((run->estimate.tcp_in_flange[0] - truth.tools[0].tcp_in_flange).norm(), 1e-6);
  EXPECT_LT(
      (run->estimate.base_from_sensor.translation - truth.base_from_sensor.translation).norm(),
      1e-6);
  // 1e-6 mm at the 100 mm lever arm.
  EXPECT_LT(
      RotationErrorDeg(run->estimate.base_from_sensor.rotation, truth.base_from_sensor.rotation) *
          kDegToRad * kLeverArmMm,
      1e-6);
}

TEST(FixedBeamPlanTest, NoiseFreeRunRecoversTheLatencyWhenEstimated) {
  Scenario truth = Fork();
  std::mt19937_64 rng(4);
  std::unique_ptr<FixedBeamCell> cell = QuietCell(truth, &rng, 3.0);
  Session log = EmptyLog(truth);
  FixedBeamPlanOptions options = Tight();
  options.estimate_latency = true;
  const StatusOr<FixedBeamPlanRun> run =
      RunFixedBeamPlan(options, Nominal(truth), cell.get(), &log);
  ASSERT_TRUE(run.ok()) << run.status().message();
  EXPECT_TRUE(run->reached);
  EXPECT_LT(run->passes, 36);
  EXPECT_NEAR(run->estimate.latency_ms, 3.0, 1e-6);
  EXPECT_LT((run->estimate.tcp_in_flange[0] - truth.tools[0].tcp_in_flange).norm(), 1e-6);
}

// The seed leaves the sensor's tilt at about 0.12 deg 1-sigma on this fork
// (docs/PLANNER.md); a sensor target of 0.05 deg has the plan add passes
// until it predicts it, and the adaptive run stop only when its estimate
// has it too.
TEST(FixedBeamPlanTest, SensorTargetsAddPassesUntilMet) {
  const Scenario s = Fork();
  FixedBeamPlanOptions options;
  const StatusOr<FixedBeamPlan> tool_only = PlanFixedBeam(options, s);
  options.sensor_rotation_sigma_deg = 0.05;
  options.sensor_position_sigma_mm = 0.005;
  const StatusOr<FixedBeamPlan> plan = PlanFixedBeam(options, s);
  ASSERT_TRUE(tool_only.ok() && plan.ok());
  EXPECT_GT(tool_only->predicted.sensor_rotation_sigma.maxCoeff(), 0.05 * kDegToRad);
  EXPECT_TRUE(plan->reaches_target);
  EXPECT_LE(plan->predicted.sensor_rotation_sigma.maxCoeff(), 0.85 * 0.05 * kDegToRad);
  EXPECT_LE(plan->predicted.sensor_position_sigma.maxCoeff(), 0.85 * 0.005);
  EXPECT_GT(plan->passes.size(), tool_only->passes.size());
  std::mt19937_64 rng(8);
  std::unique_ptr<FixedBeamCell> cell = QuietCell(s, &rng);
  Session log = EmptyLog(s);
  const StatusOr<FixedBeamPlanRun> run = RunFixedBeamPlan(options, Nominal(s), cell.get(), &log);
  ASSERT_TRUE(run.ok()) << run.status().message();
  EXPECT_TRUE(run->reached);
  EXPECT_LE(run->precision.sensor_rotation_sigma.maxCoeff(), 0.05 * kDegToRad);
  EXPECT_LE(run->precision.sensor_position_sigma.maxCoeff(), 0.005);
  EXPECT_LT((run->estimate.tcp_in_flange[0] - s.tools[0].tcp_in_flange).norm(), 1e-6);
}

TEST(FixedBeamPlanTest, AStopFromTheCallbackEndsTheRunWithTheLogWhole) {
  const Scenario truth = Fork();
  std::mt19937_64 rng(5);
  std::unique_ptr<FixedBeamCell> cell = QuietCell(truth, &rng);
  Session log = EmptyLog(truth);
  const StatusOr<FixedBeamPlanRun> run =
      RunFixedBeamPlan(FixedBeamPlanOptions(), truth, cell.get(), &log, [](const Session& s) {
        return s.observations.size() >= 3 ? Status::Failed("stopped") : Status::Ok();
      });
  ASSERT_FALSE(run.ok());
  EXPECT_EQ(run.status().message(), "stopped");
  EXPECT_EQ(log.observations.size(), 3u);
}

// A cell that faults on its 10th pass (after the seed, in the planned
// passes): the run fails with the cell's error, and the log holds the
// passes before it.
class FaultyCell : public PassCell {
 public:
  explicit FaultyCell(FixedBeamCell* cell) : cell_(cell) {}
  StatusOr<std::vector<Edge>> Pass(const Pose& from, const Pose& to, double speed_mm_s) override {
    if (++passes_ == 10) return Status::Failed("pass 10: the controller did not answer");
    return cell_->Pass(from, to, speed_mm_s);
  }
  double ElapsedSeconds() const override { return cell_->ElapsedSeconds(); }

 private:
  FixedBeamCell* cell_;
  int passes_ = 0;
};

TEST(FixedBeamPlanTest, ACellFaultEndsTheRunWithTheLogWhole) {
  const Scenario s = Fork();
  std::mt19937_64 rng(9);
  std::unique_ptr<FixedBeamCell> inner = QuietCell(s, &rng);
  FaultyCell cell(inner.get());
  Session log = EmptyLog(s);
  const StatusOr<FixedBeamPlanRun> run = RunFixedBeamPlan(Tight(), s, &cell, &log);
  ASSERT_FALSE(run.ok());
  EXPECT_EQ(run.status().message(), "pass 10: the controller did not answer");
  ASSERT_EQ(log.observations.size(), 9u);
  EXPECT_EQ(log.observations.back().id, "p8");
}

TEST(FixedBeamPlanTest, BadOptionsAreRefusedByName) {
  FixedBeamPlanOptions options;
  options.target_mm = 0.0;
  const StatusOr<FixedBeamPlan> plan = PlanFixedBeam(options, Fork());
  ASSERT_FALSE(plan.ok());
  EXPECT_EQ(plan.status().code(), StatusCode::kInvalidInput);
  EXPECT_NE(plan.status().message().find("target_mm"), std::string::npos);
  FixedBeamPlanOptions few;
  few.max_passes = 2;  // The seed alone has 8.
  std::mt19937_64 rng(6);
  const Scenario s = Fork();
  std::unique_ptr<FixedBeamCell> cell = QuietCell(s, &rng);
  Session log = EmptyLog(s);
  const StatusOr<FixedBeamPlanRun> run = RunFixedBeamPlan(few, s, cell.get(), &log);
  ASSERT_FALSE(run.ok());
  EXPECT_NE(run.status().message().find("max_passes"), std::string::npos);
}

}  // namespace
}  // namespace beamcal
