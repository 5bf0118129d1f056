// Mapping of the simulation flags into options (simulate, plan, demo, bench).
#ifndef BEAMCAL_CLI_SIMULATION_FLAGS_H_
#define BEAMCAL_CLI_SIMULATION_FLAGS_H_

#include "bench/simulation.h"
#include "core/status.h"

namespace beamcal::cli {

// --scenario, --plan, --seed, --sigma-edge, --target-mm, --two-way,
// --spurious, --latency-ms.
StatusOr<SimulationOptions> SimulationOptionsFromFlags();

}  // namespace beamcal::cli

#endif  // BEAMCAL_CLI_SIMULATION_FLAGS_H_
