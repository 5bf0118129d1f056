// The simulated fixed-beam unit from the flags (simulate and sim-driver
// --device=fixed-beam).
#ifndef BEAMCAL_CLI_FIXED_BEAM_FLAGS_H_
#define BEAMCAL_CLI_FIXED_BEAM_FLAGS_H_

#include <random>

#include "core/session.h"
#include "core/status.h"
#include "motions/fixed_beam_plan.h"
#include "sim/fixed_beam_cell.h"
#include "sim/scenario.h"

namespace beamcal::cli {

struct FixedBeamRun {
  ForkGeometry fork;
  FixedBeamCellOptions cell;
  SearchPattern pattern;
  bool minimal = false;  // --plan=minimal: the planner rather than the standard pattern.
  FixedBeamPlanOptions plan;
};

// --scenario, --sigma-edge, --beam-width, --latency-ms, --jitter-ms,
// --path-mm, --fork-beams, --fork-angle-deg, --fork-gap-mm, --speed-mm-s;
// the actuated sensor's flags are refused.
StatusOr<FixedBeamRun> FixedBeamRunFromFlags();

// The fork cell of --scenario: paper the set fork, random one drawn from `rng`.
Scenario FixedBeamScenario(const FixedBeamRun& run, std::mt19937_64* rng);

// The fixed-beam planner's targets from the flags: --target-mm (the p95 of
// |dt|, 0.05 mm unless given; in [1e-4, 10] mm), --sensor-rot-sigma-deg and
// --sensor-p-sigma-mm (0: none; else in [1e-4, 10]).
Status PlannerTargetsFromFlags(FixedBeamPlanOptions* plan);

}  // namespace beamcal::cli

#endif  // BEAMCAL_CLI_FIXED_BEAM_FLAGS_H_
