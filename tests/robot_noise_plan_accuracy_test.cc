// The minimal plan with robot noise (issue 17; ctest label "accuracy"): the
// plan chosen with the robot's noise known to the planner against the plan
// chosen as if the robot were exact, on cells with a 300 mm tool where the
// robot's rotation noise dominates (docs/PLANNER.md has the numbers).
//
// Both plans get a target they cannot reach (0.001 mm), so both take the
// budget of 8 robot poses (one locate a pose until the tool is determined,
// then 4, 8 at the last): the difference is the choice of poses, not where
// the plan stops. With the
// default target the exact-robot plan also stops early, at 6 poses, sure it
// has reached 0.017 mm.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>

#include "bench/monte_carlo.h"
#include "estimator/covariance.h"
#include "estimator/estimate.h"
#include "locate/locate.h"
#include "motions/procedure.h"
#include "sim/scenario.h"
#include "sim/simulated_cell.h"

namespace beamcal {
namespace {

// sigma_edge 0.01 mm: located TCPs to (0.0035, 0.0035, 0.0071) mm. The robot
// at 0.005 mm and 0.01 deg per axis: 0.052 mm across a 300 mm tool, ten
// times the located TCP's noise.
constexpr double kSigmaEdge = 0.01;
constexpr double kToolMm = 300.0;
const RobotNoise kRobot{0.005, 0.01};

// A random cell (sim/scenario.h) with its tool made 300 mm long (its lean
// kept) and the start TCP where the random cell put it.
Scenario LongToolCell(uint64_t seed) {
  std::mt19937_64 rng(seed);
  Scenario s = RandomScenario(&rng, kSigmaEdge);
  ToolTruth& tool = s.tools[0];
  const Eigen::Vector3d start_tcp =
      s.base_from_sensor.Inverse() * (s.start_base_from_flange * tool.tcp_in_flange);
  tool.tcp_in_flange = kToolMm * tool.tcp_in_flange.normalized();
  s.start_base_from_flange = FlangeForTcp(s.base_from_sensor, s.start_base_from_flange.rotation,
                                          tool.tcp_in_flange, start_tcp);
  return s;
}

// The minimal plan on `cell`: planned with the robot's noise (robot_aware) or
// as if the robot were exact; run noisy (sensor and robot, draws from
// noise_seed) or noise-free (the plan's nominal run). The session declares
// the true robot noise either way: the estimate and the bound use it.
ProcedureResult RunMinimal(const Scenario& cell, bool robot_aware, bool noisy, uint64_t noise_seed,
                           const ProcedureOptions& options) {
  Scenario simulated = cell;
  SimulatedCellOptions cell_options;
  if (noisy) {
    cell_options.robot_repeatability_mm = kRobot.sigma_p;
    cell_options.robot_repeatability_deg = kRobot.sigma_rot_deg;
  } else {
    simulated.sensor.sigma_edge.reset();
  }
  std::mt19937_64 rng(noise_seed);
  StatusOr<std::unique_ptr<SimulatedCell>> sim =
      SimulatedCell::Create(simulated, cell_options, &rng);
  EXPECT_TRUE(sim.ok()) << sim.status().message();
  if (!sim.ok()) return ProcedureResult();
  Session skeleton = cell.SessionSkeleton();
  SetLocateNoise(options.two_way, options.locate, &skeleton);
  if (robot_aware) skeleton.robot = kRobot;
  ProcedureResult result = RunProcedure(sim->get(), skeleton, options);
  result.session.robot = kRobot;
  return result;
}

// The poses of a nominal run, commanded open loop on the noisy cell (draws
// from noise_seed): the plan's own session with fresh sensor and robot noise.
// The adaptive plan chosen as if the robot were exact does not complete on a
// noisy robot (its innovation gate stops it), so its spread is measured so.
Session ReplayNoisy(const Scenario& cell, const ProcedureResult& nominal, uint64_t noise_seed) {
  SimulatedCellOptions cell_options;
  cell_options.robot_repeatability_mm = kRobot.sigma_p;
  cell_options.robot_repeatability_deg = kRobot.sigma_rot_deg;
  std::mt19937_64 rng(noise_seed);
  StatusOr<std::unique_ptr<SimulatedCell>> sim = SimulatedCell::Create(cell, cell_options, &rng);
  EXPECT_TRUE(sim.ok()) << sim.status().message();
  Session s = nominal.session;
  s.observations.clear();
  if (!sim.ok()) return s;
  Pose flange = (*sim)->FlangePose();
  for (const ExecutedStep& step : nominal.steps) {
    Status status;
    if (step.kind == ExecutedStep::Kind::kMoveSensor) status = (*sim)->MoveAxes(step.axes);
    if (step.kind == ExecutedStep::Kind::kMoveFlange) {
      status = (*sim)->MoveFlange(step.flange);
      flange = step.flange;
    }
    EXPECT_TRUE(status.ok()) << status.message();
    if (step.kind != ExecutedStep::Kind::kLocate) continue;
    LocateRequest request;
    request.expected_tcp_in_sensor = step.located_tcp;
    request.search_radius_mm = 1.0;  // The robot's noise is 0.05 mm at the TCP.
    request.search_height_mm = 5.0;
    const LocateResult located = LocateOn(sim->get(), cell.tools[0].radius, request);
    StatusOr<Observation> o =
        ObservationFromLocate(located, flange, "replay-" + std::to_string(s.observations.size()),
                              cell.tools[0].name, step.stage);
    EXPECT_TRUE(o.ok()) << o.status().message();
    if (o.ok()) s.observations.push_back(std::move(*o));
  }
  return s;
}

// The tool offset's 1-sigma RMS (sqrt of the trace of its CRLB block) of a
// nominal session under the true noise it declares.
double PredictedToolRmse(const Session& s) {
  const StatusOr<CramerRaoBound> bound =
      ComputeCramerRaoBound(s, TruthOf(s), ProblemOptions::WithNoiseOf(s));
  EXPECT_TRUE(bound.ok()) << bound.status().message();
  return bound.ok() ? bound->ToolRmse(s.tools[0].name) : INFINITY;
}

// The smallest eigenvalue of the mean of u u^T over the robot poses of a
// run, u the tool's axis R_F t / |t| in {S}: 0 when every pose holds the
// tool along one line, 1/3 when the axes spread evenly.
double AxisSpread(const Scenario& cell, const Session& s) {
  const Eigen::Matrix3d rs = cell.base_from_sensor.RotationMatrix();
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  int poses = 0;
  const Observation* last = nullptr;
  for (const Observation& o : s.observations) {
    if (last && last->base_from_flange.translation == o.base_from_flange.translation) continue;
    last = &o;
    const Eigen::Vector3d u =
        (rs.transpose() * (o.base_from_flange.rotation * cell.tools[0].tcp_in_flange)).normalized();
    scatter += u * u.transpose();
    ++poses;
  }
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter / poses).eigenvalues()(0);
}

ProcedureOptions BudgetOptions() {
  ProcedureOptions options;
  options.plan = PlanKind::kMinimal;
  options.target_mm = 0.001;  // Unreachable: both plans take the whole budget.
  return options;
}

// On 20 long-tool cells, the predicted tool precision under the true noise
// (the CRLB of each plan's nominal run). Measured: exact-robot / robot-aware
// RMS over the cells 0.0863 / 0.0541 mm = 1.60, per cell 1.06 to 2.11. The
// nominal runs are noise-free, so these numbers have no Monte Carlo error;
// the bound 1.45 is the Monte Carlo test's below, and every cell must gain.
// Why: for a located TCP the tool block of the information,
// R_F^T R_S C^-1 R_S^T R_F = (sigma^2 I + sigma_p^2 I + sigma_rot^2 [t]x [t]x^T)^-1
// with isotropic sensor noise, is the same at every pose: precise along the
// tool (0.0071 mm), poor across it (0.052 mm). The gain comes through the
// sensor position, common to all poses: the robot-aware plan turns the
// tool's axis about in {S} so that its precise component sees p_S from
// several directions (the smallest eigenvalue of the axes' scatter, mean
// over the cells, 0.045 against 0.0059 for the exact-robot plan, whose poses
// keep the tool near its start direction and repeat poses). The planner
// gets there from either place it uses the robot's noise: with it only in
// the candidates' information (InformationOf), or only in the data's
// (PlanningModel::Update), the ratio is 1.60 and 1.64; without both it is 1,
// and this test fails.
TEST(RobotNoisePlanAccuracyTest, RobotAwarePlanIsMorePreciseUnderTheTrueNoise) {
  const ProcedureOptions options = BudgetOptions();
  double sum_sq[2] = {0.0, 0.0}, spread[2] = {0.0, 0.0};
  constexpr int kCells = 20;
  for (int c = 0; c < kCells; ++c) {
    const Scenario cell = LongToolCell(1700 + c);
    double rmse[2];
    for (int aware = 0; aware < 2; ++aware) {
      const ProcedureResult nominal = RunMinimal(cell, aware, false, 1, options);
      ASSERT_TRUE(nominal.status.ok()) << "cell " << c << ": " << nominal.status.message();
      EXPECT_EQ(nominal.robot_poses, options.max_robot_poses);
      rmse[aware] = PredictedToolRmse(nominal.session);
      sum_sq[aware] += rmse[aware] * rmse[aware];
      spread[aware] += AxisSpread(cell, nominal.session) / kCells;
    }
    EXPECT_GT(rmse[0], rmse[1]) << "cell " << c;
  }
  const double exact = std::sqrt(sum_sq[0] / kCells), aware = std::sqrt(sum_sq[1] / kCells);
  std::printf(
      "predicted tool RMSE under the true noise, %d cells: exact-robot plan %.5f mm, "
      "robot-aware %.5f mm (ratio %.3f); tool axis spread %.4f / %.4f\n",
      kCells, exact, aware, exact / aware, spread[0], spread[1]);
  EXPECT_GE(exact / aware, 1.45);
  EXPECT_GT(spread[1], 2.0 * spread[0]);
}

// The Monte Carlo on 6 of the cells, 200 runs each: the robot-aware plan run
// adaptively on the noisy cell, the exact-robot plan's nominal poses
// commanded open loop (run adaptively on a noisy robot, its innovation gate
// stops it: 0 to 3 of 200 runs completed per cell). Each estimate declares
// the true robot noise. The RMSE of 200 3-dof errors has a relative standard
// error of 1 / sqrt(2 * 3 * 200) = 2.9%, so 15% per cell is five of them;
// pooled over 1200 errors 1.2%, and the ratio of two 1.7%. Measured: pooled
// exact / aware 0.0851 / 0.0526 mm = 1.62; 1.45 is six standard errors
// below it, and far above 1, where a planner that stopped preferring these
// poses would land. The robot-aware plan's prediction against its spread:
// 0.94 to 1.07 per cell (the
// exact-robot plan's open-loop replay against its own: 0.93 to 1.04).
TEST(RobotNoisePlanAccuracyTest, MonteCarloConfirmsAndMatchesThePrediction) {
  const ProcedureOptions options = BudgetOptions();
  constexpr int kCells = 6, kTrials = 200;
  double sum_sq[2] = {0.0, 0.0};
  int runs[2] = {0, 0};
  for (int c = 0; c < kCells; ++c) {
    const Scenario cell = LongToolCell(1700 + c);
    for (int aware = 0; aware < 2; ++aware) {
      const ProcedureResult nominal = RunMinimal(cell, aware, false, 1, options);
      ASSERT_TRUE(nominal.status.ok()) << "cell " << c << ": " << nominal.status.message();
      const double predicted = PredictedToolRmse(nominal.session);
      double cell_sq = 0.0;
      int n = 0;
      for (int trial = 0; trial < kTrials; ++trial) {
        Session session;
        if (aware) {
          const ProcedureResult run = RunMinimal(cell, true, true, 100000 + trial, options);
          EXPECT_TRUE(run.status.ok())
              << "cell " << c << " trial " << trial << ": " << run.status.message();
          if (!run.status.ok()) continue;
          session = run.session;
        } else {
          session = ReplayNoisy(cell, nominal, 100000 + trial);
        }
        const StatusOr<CalibrationResult> r = Estimate(session, EstimateOptions());
        EXPECT_TRUE(r.ok()) << "cell " << c << " trial " << trial << ": " << r.status().message();
        if (!r.ok()) continue;
        cell_sq += r->truth_error->tool_offset_mm[0].second.squaredNorm();
        ++n;
      }
      ASSERT_GT(n, 0);
      const double observed = std::sqrt(cell_sq / n);
      std::printf("cell %d %s: predicted %.5f mm, Monte Carlo %.5f mm over %d (ratio %.3f)\n", c,
                  aware ? "robot-aware" : "exact-robot", predicted, observed, n,
                  observed / predicted);
      EXPECT_NEAR(observed / predicted, 1.0, 0.15) << "cell " << c << (aware ? " aware" : " exact");
      sum_sq[aware] += cell_sq;
      runs[aware] += n;
    }
  }
  const double exact = std::sqrt(sum_sq[0] / runs[0]), aware = std::sqrt(sum_sq[1] / runs[1]);
  std::printf("Monte Carlo tool RMSE: exact-robot plan %.5f mm, robot-aware %.5f mm (ratio %.3f)\n",
              exact, aware, exact / aware);
  EXPECT_GE(exact / aware, 1.45);
}

}  // namespace
}  // namespace beamcal
