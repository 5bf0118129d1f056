// The minimal plan with robot noise (issue 17; ctest label "accuracy"): the
// plan chosen with the robot's noise known to the planner against the plan
// chosen as if the robot were exact, on cells with a 300 mm tool where the
// robot's rotation noise dominates.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <cstdlib>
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

struct Precision {
  double tool_mm = 0.0;      // RMS |dt|.
  double rot_deg = 0.0;      // RMS of the sensor rotation error (3 axes).
  double height_mm = 0.0;    // 1-sigma of the sensor position along z_B.
  double position_mm = 0.0;  // RMS |dp|.
};

// The Cramer-Rao bound of a nominal session under the true noise.
Precision Predicted(const Session& s) {
  const StatusOr<CramerRaoBound> bound =
      ComputeCramerRaoBound(s, TruthOf(s), ProblemOptions::WithNoiseOf(s));
  EXPECT_TRUE(bound.ok()) << bound.status().message();
  Precision p;
  if (!bound.ok()) return p;
  const Eigen::MatrixXd& c = bound->covariance;
  p.tool_mm = bound->ToolRmse(s.tools[0].name);
  p.rot_deg = std::sqrt(c.topLeftCorner<3, 3>().trace()) * kRadToDeg;
  p.position_mm = std::sqrt(c.block<3, 3>(3, 3).trace());
  p.height_mm = std::sqrt(c(5, 5));
  return p;
}

// The poses of a run as the tool's axis in {S}: tilt of a = R_F t from the
// sensor's z axis (deg), its horizontal lever |a_xy| (mm).
void PrintPoses(const char* label, const Scenario& cell, const ProcedureResult& r) {
  const Eigen::Matrix3d rs = cell.base_from_sensor.RotationMatrix();
  std::printf("  %s: %d poses, %d locates; tool axis tilt/azimuth deg:", label, r.robot_poses,
              r.locates);
  const Observation* last = nullptr;
  for (const Observation& o : r.session.observations) {
    if (last && last->base_from_flange.translation == o.base_from_flange.translation) continue;
    last = &o;
    const Eigen::Vector3d a =
        rs.transpose() * (o.base_from_flange.rotation * cell.tools[0].tcp_in_flange);
    std::printf(" %.0f/%.0f", std::acos(std::abs(a.z()) / a.norm()) * kRadToDeg,
                std::atan2(a.y(), a.x()) * kRadToDeg);
  }
  // Spread of the tool's axis over the poses: eigenvalues of the mean of
  // u u^T (u = a / |a| per pose), the smallest two, and the mean tilt.
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  double tilt = 0.0;
  int n = 0;
  last = nullptr;
  for (const Observation& o : r.session.observations) {
    if (last && last->base_from_flange.translation == o.base_from_flange.translation) continue;
    last = &o;
    const Eigen::Vector3d u =
        (rs.transpose() * (o.base_from_flange.rotation * cell.tools[0].tcp_in_flange)).normalized();
    scatter += u * u.transpose();
    tilt += std::acos(std::abs(u.z())) * kRadToDeg;
    ++n;
  }
  const Eigen::Vector3d ev =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter / n).eigenvalues();
  std::printf("\n  %s spread: eig %.4f %.4f, mean tilt %.1f deg\n", label, ev(0), ev(1), tilt / n);
}

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v ? std::atoi(v) : fallback;
}

TEST(RobotNoisePlanAccuracyTest, Measure) {
  ProcedureOptions options;
  options.plan = PlanKind::kMinimal;
  options.target_mm = EnvInt("H17_TARGET_UM", 20) * 1e-3;
  const int cells = EnvInt("H17_CELLS", 10);
  const int trials = EnvInt("H17_TRIALS", 0);
  for (int c = 0; c < cells; ++c) {
    const Scenario cell = LongToolCell(1700 + c);
    Precision pred[2];
    for (int aware = 0; aware < 2; ++aware) {
      const ProcedureResult nominal = RunMinimal(cell, aware, false, 1, options);
      if (!nominal.status.ok()) {
        std::printf("cell %d %s nominal: %s\n", c, aware ? "aware" : "exact",
                    nominal.status.message().c_str());
        for (const ExecutedStep& st : nominal.steps) {
          if (st.kind != ExecutedStep::Kind::kMoveFlange) continue;
          const Eigen::Vector3d a = cell.base_from_sensor.rotation.conjugate() *
                                    (st.flange.rotation * cell.tools[0].tcp_in_flange);
          std::printf("   move %s tilt %.1f\n", st.stage.c_str(),
                      std::acos(std::abs(a.z()) / a.norm()) * kRadToDeg);
        }
        continue;
      }
      pred[aware] = Predicted(nominal.session);
      std::printf("cell %d %s: predicted tool %.5f mm, rot %.5f deg, height %.5f mm, pos %.5f mm\n",
                  c, aware ? "aware" : "exact", pred[aware].tool_mm, pred[aware].rot_deg,
                  pred[aware].height_mm, pred[aware].position_mm);
      PrintPoses(aware ? "aware" : "exact", cell, nominal);
      if (trials == 0) continue;
      double sum_t = 0, sum_r = 0, sum_p = 0;
      int n = 0, completed = 0;
      for (int trial = 0; trial < trials; ++trial) {
        const ProcedureResult noisy = RunMinimal(cell, aware, true, 100000 + trial, options);
        completed += noisy.status.ok();
        if (aware && !noisy.status.ok())
          std::printf("  aware trial %d: %s\n", trial, noisy.status.message().c_str());
        if (aware && !noisy.status.ok() && EnvInt("H17_DEBUG", 0))
          for (const ExecutedStep& st : noisy.steps) {
            const Eigen::Vector3d a = cell.base_from_sensor.rotation.conjugate() *
                                      (st.flange.rotation * cell.tools[0].tcp_in_flange);
            if (st.kind == ExecutedStep::Kind::kMoveFlange)
              std::printf(
                  "    move %s tilt %.1f rot from start %.1f deg\n", st.stage.c_str(),
                  std::acos(std::abs(a.z()) / a.norm()) * kRadToDeg,
                  RotationErrorDeg(st.flange.rotation, cell.start_base_from_flange.rotation));
            if (st.kind == ExecutedStep::Kind::kLocate)
              std::printf("    locate sigma %.3f %.3f %.3f miss %.3f p95 %.3g\n",
                          st.predicted_sigma.x(), st.predicted_sigma.y(), st.predicted_sigma.z(),
                          (st.located_tcp - st.predicted_tcp).norm(), st.predicted_tool_p95_mm);
          }
        const Session replayed = ReplayNoisy(cell, nominal, 100000 + trial);
        const StatusOr<CalibrationResult> r =
            Estimate(EnvInt("H17_ADAPTIVE", 0) ? noisy.session : replayed, EstimateOptions());
        if (!r.ok()) continue;
        sum_t += r->truth_error->tool_offset_mm[0].second.squaredNorm();
        sum_r += r->truth_error->sensor_rot_deg * r->truth_error->sensor_rot_deg;
        sum_p += r->truth_error->sensor_p_mm * r->truth_error->sensor_p_mm;
        ++n;
      }
      std::printf("  adaptive completed %d/%d\n", completed, trials);
      std::printf("  MC %d/%d: tool %.5f mm (ratio %.3f), rot %.5f deg, pos %.5f mm\n", n, trials,
                  std::sqrt(sum_t / n), std::sqrt(sum_t / n) / pred[aware].tool_mm,
                  std::sqrt(sum_r / n), std::sqrt(sum_p / n));
    }
    std::printf("cell %d: exact/aware predicted tool %.3f\n", c, pred[0].tool_mm / pred[1].tool_mm);
  }
}

}  // namespace
}  // namespace beamcal
