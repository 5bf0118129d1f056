#include "bench/simulation.h"

#include <random>

#include "glog/logging.h"

namespace beamcal {

StatusOr<SimulationRun> Simulate(const SimulationOptions& options) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  std::mt19937_64 rng(options.seed);
  SimulationRun run;
  run.scenario = options.scenario == "paper" ? PaperScenario(options.sigma_edge)
                                             : RandomScenario(&rng, options.sigma_edge);
  run.scenario.sensor.beam_width = options.beam_width;
  Scenario simulated = run.scenario;
  if (options.noise_free) simulated.sensor.sigma_edge.reset();
  SimulatedCellOptions cell_options = options.cell;
  if (options.noise_free) {
    cell_options.robot_repeatability_mm = 0.0;
    cell_options.robot_repeatability_deg = 0.0;
  }
  StatusOr<std::unique_ptr<SimulatedCell>> cell =
      SimulatedCell::Create(simulated, cell_options, &rng);
  if (!cell.ok()) return cell.status();
  // The session carries the scenario's noise level even when the run is
  // noise-free (a plan's nominal run).
  Session skeleton = run.scenario.SessionSkeleton();
  const bool exact = !run.scenario.sensor.sigma_edge;
  if (exact) {
    // Noise-free: planned for exact locates (the planner's smallest noise
    // level), as short as a run with tiny noise; the session states no noise.
    skeleton.sensor.sigma_tcp_xyz = Eigen::Vector3d::Zero();
  } else {
    SetLocateNoise(options.procedure.two_way, options.procedure.locate, &skeleton);
  }
  // The robot's repeatability, as the cell's owner would declare it (also
  // for a noise-free run: the planner plans for it).
  const RobotNoise robot{options.cell.robot_repeatability_mm, options.cell.robot_repeatability_deg};
  if (!robot.IsZero()) skeleton.robot = robot;
  run.procedure = RunProcedure(cell->get(), skeleton, options.procedure);
  if (exact) run.procedure.session.sensor.sigma_tcp_xyz.reset();
  run.trial.session = run.procedure.session;  // The skeleton's truth included.
  run.trial.robot_poses = run.procedure.robot_poses;
  run.trial.locates = run.procedure.locates;
  run.trial.cycle_time_s = run.procedure.cycle_time_s;
  return run;
}

StatusOr<TrialSession> SimulateTrial(const SimulationOptions& options) {
  StatusOr<SimulationRun> run = Simulate(options);
  if (!run.ok()) return run.status();
  if (!run->procedure.status.ok()) return run->procedure.status;
  return std::move(run->trial);
}

}  // namespace beamcal
