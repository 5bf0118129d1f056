#include "bench/fixed_beam_trial.h"

#include <memory>
#include <utility>

#include "motions/fixed_beam_run.h"
#include "sim/fixed_beam_cell.h"

namespace beamcal {

Scenario RandomFixedBeamCell(double sigma_edge, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  ForkGeometry fork;
  fork.beams = unit(*rng) < 0.5 ? 2 : 3;
  fork.angle_deg = 50.0 + 40.0 * unit(*rng);
  fork.plane_gap_mm = unit(*rng) < 0.5 ? 0.0 : 6.0 * unit(*rng);
  fork.sigma_edge = sigma_edge;
  return RandomForkScenario(fork, rng);
}

namespace {

// The cell's noise and latency of `options`.
FixedBeamCellOptions CellOptions(const FixedBeamTrialOptions& options) {
  FixedBeamCellOptions cell;
  cell.latency_ms = options.latency_ms;
  cell.jitter_ms = options.jitter_ms;
  cell.path_mm = options.path_mm;
  return cell;
}

}  // namespace

StatusOr<TrialSession> FixedBeamSearch(const Scenario& cell, const FixedBeamTrialOptions& options,
                                       std::mt19937_64* rng) {
  StatusOr<std::unique_ptr<FixedBeamCell>> unit =
      FixedBeamCell::Create(cell, CellOptions(options), rng);
  if (!unit.ok()) return unit.status();
  SearchPattern pattern;
  pattern.speeds_mm_s = {options.speed_mm_s};
  StatusOr<Session> session = RunSearchPattern(pattern, unit->get());
  if (!session.ok()) return session.status();
  TrialSession trial;
  trial.session = std::move(*session);
  trial.robot_poses = static_cast<int>(trial.session.observations.size());
  trial.cycle_time_s = (*unit)->ElapsedSeconds();
  trial.latency_ms = options.latency_ms;
  return trial;
}

StatusOr<TrialSession> SimulateFixedBeamTrial(const FixedBeamTrialOptions& options, uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Scenario cell = RandomFixedBeamCell(options.SigmaEdgeMm(), &rng);
  return FixedBeamSearch(cell, options, &rng);
}

Scenario PerturbedNominal(const Scenario& truth, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Scenario nominal = truth;
  const Eigen::Vector3d axis = Eigen::Vector3d(u(*rng), u(*rng), u(*rng)).normalized();
  nominal.base_from_sensor.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(u(*rng) * kDegToRad, axis)) *
      nominal.base_from_sensor.rotation;
  nominal.base_from_sensor.translation += 2.0 * Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  nominal.tools[0].tcp_in_flange += 2.0 * Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  return nominal;
}

StatusOr<PlannedTrial> FixedBeamPlanned(const Scenario& cell, const FixedBeamTrialOptions& options,
                                        const FixedBeamPlanOptions& plan, std::mt19937_64* rng) {
  const Scenario nominal = PerturbedNominal(cell, rng);
  StatusOr<std::unique_ptr<FixedBeamCell>> unit =
      FixedBeamCell::Create(cell, CellOptions(options), rng);
  if (!unit.ok()) return unit.status();
  PlannedTrial out;
  TrialSession& trial = out.trial;
  trial.session = cell.SessionSkeleton();
  trial.session.observations.clear();
  DeclarePathNoise(CellOptions(options), &trial.session);
  StatusOr<FixedBeamPlanRun> run = RunFixedBeamPlan(plan, nominal, unit->get(), &trial.session);
  if (!run.ok()) return run.status();
  out.run = std::move(*run);
  trial.robot_poses = out.run.passes;
  trial.cycle_time_s = out.run.cycle_time_s;
  trial.latency_ms = options.latency_ms;
  return out;
}

StatusOr<TrialSession> SimulateFixedBeamPlanTrial(const FixedBeamTrialOptions& options,
                                                  uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Scenario cell = RandomFixedBeamCell(options.SigmaEdgeMm(), &rng);
  FixedBeamPlanOptions plan;
  plan.speed_mm_s = options.speed_mm_s;
  plan.estimate_latency = options.latency_ms > 0.0;
  StatusOr<PlannedTrial> planned = FixedBeamPlanned(cell, options, plan, &rng);
  if (!planned.ok()) return planned.status();
  return std::move(planned->trial);
}

}  // namespace beamcal
