#include "bench/fixed_beam_trial.h"

#include <memory>
#include <utility>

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

StatusOr<TrialSession> FixedBeamSearch(const Scenario& cell, const FixedBeamTrialOptions& options,
                                       std::mt19937_64* rng) {
  FixedBeamCellOptions cell_options;
  cell_options.latency_ms = options.latency_ms;
  cell_options.jitter_ms = options.jitter_ms;
  cell_options.path_mm = options.path_mm;
  StatusOr<std::unique_ptr<FixedBeamCell>> unit = FixedBeamCell::Create(cell, cell_options, rng);
  if (!unit.ok()) return unit.status();
  SearchPattern pattern;
  pattern.speeds_mm_s = {options.speed_mm_s};
  StatusOr<Session> session = RunSearchPattern(pattern, unit->get());
  if (!session.ok()) return session.status();
  TrialSession trial;
  trial.session = std::move(*session);
  if (options.path_mm > 0.0) trial.session.robot = RobotNoise{options.path_mm, 0.0};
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

}  // namespace beamcal
