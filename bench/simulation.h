// A simulated calibration run: scenario (paper or random), the adaptive
// procedure with a plan on the simulated cell, and the session it writes.
// Used by `beamcal simulate`, `plan`, `demo` and the benchmark.
#ifndef BEAMCAL_BENCH_SIMULATION_H_
#define BEAMCAL_BENCH_SIMULATION_H_

#include <cstdint>
#include <string>

#include "bench/monte_carlo.h"
#include "core/option_check.h"
#include "core/status.h"
#include "motions/procedure.h"
#include "sim/scenario.h"
#include "sim/simulated_cell.h"

namespace beamcal {

struct SimulationOptions {
  std::string scenario = "paper";  // "paper" or "random".
  uint64_t seed = 1;               // Drives the random scenario and all noise.
  double sigma_edge = 0.01;        // mm; 0: noise-free.
  // Simulate without noise, but let the session (and the planner) assume
  // sigma_edge and the cell's robot repeatability: the nominal run of a plan.
  bool noise_free = false;
  // The sensor's beam width, mm (FORMAT.md `sensor.beam_width`): a beam is
  // blocked within radius + beam_width / 2 of the TCP. >= 0.
  double beam_width = 0.0;
  SimulatedCellOptions cell;   // Latency, spurious interruptions, speeds...
  ProcedureOptions procedure;  // The plan and its constraints.

  Status Check() const {
    return OptionCheck("SimulationOptions")
        .That(scenario == "paper" || scenario == "random", "scenario",
              "\"" + scenario + "\" is not one of paper, random")
        .AtLeast("sigma_edge", sigma_edge, 0.0)
        .AtLeast("beam_width", beam_width, 0.0)
        .Member("cell", cell.Check())
        .Member("procedure", procedure.Check());
  }
};

struct SimulationRun {
  Scenario scenario;
  ProcedureResult procedure;
  TrialSession trial;  // The session with its truth, and the cost of the run.
};

// Fails only if the cell cannot be set up; a procedure that stops early is
// reported in procedure.status, and the session it wrote so far is kept.
StatusOr<SimulationRun> Simulate(const SimulationOptions& options);

// The trial of a completed run; a procedure that stopped early is an error.
StatusOr<TrialSession> SimulateTrial(const SimulationOptions& options);

}  // namespace beamcal

#endif  // BEAMCAL_BENCH_SIMULATION_H_
