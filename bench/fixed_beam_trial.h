// Trials of a simulated fixed-beam unit for the bench and the accuracy
// tests: a random fork cell and the standard search pattern on it
// (sim/fixed_beam_cell.h), or the fixed-beam planner's run.
#ifndef BEAMCAL_BENCH_FIXED_BEAM_TRIAL_H_
#define BEAMCAL_BENCH_FIXED_BEAM_TRIAL_H_

#include <cstdint>
#include <random>

#include "bench/monte_carlo.h"
#include "core/status.h"
#include "motions/fixed_beam_run.h"
#include "sim/scenario.h"

namespace beamcal {

struct FixedBeamTrialOptions {
  // Every pass of the pattern at this speed, mm/s, both ways.
  double speed_mm_s = 100.0;
  // The cell's latency; the session does not declare it.
  double latency_ms = 0.0;
  // Timing jitter of each latch: at speed_mm_s it is N(0, speed x jitter)
  // along the path, the noise the model whitens; the session declares that
  // as sigma_edge. > 0.
  double jitter_ms = 0.1;
  // The robot's path repeatability: each latched position off by N(0,
  // path_mm) per axis of {B}; the session declares it as robot.sigma_p. 0
  // or >= RobotNoise::kMinSigmaMm.
  double path_mm = 0.0;

  double SigmaEdgeMm() const { return speed_mm_s * jitter_ms * 1e-3; }
};

// A random fork cell (RandomForkScenario): 2 or 3 beams 50-90 deg apart, in
// one plane or 0-6 mm apart, declaring sigma_edge.
Scenario RandomFixedBeamCell(double sigma_edge, std::mt19937_64* rng);

// The search pattern on `cell` with the options' noise and latency: the
// session (its truth the cell's), its passes as robot poses, its cycle time,
// and the true latency.
StatusOr<TrialSession> FixedBeamSearch(const Scenario& cell, const FixedBeamTrialOptions& options,
                                       std::mt19937_64* rng);

// One trial from its seed: RandomFixedBeamCell, then FixedBeamSearch.
StatusOr<TrialSession> SimulateFixedBeamTrial(const FixedBeamTrialOptions& options, uint64_t seed);

// The nominal values a real cell starts from: `truth` with the sensor
// turned by up to 1 deg about a random axis and moved by up to 2 mm per
// axis, the tool offset up to 2 mm per axis off.
Scenario PerturbedNominal(const Scenario& truth, std::mt19937_64* rng);

// The fixed-beam planner's adaptive run (motions/fixed_beam_run.h) with
// `plan` on `cell` from PerturbedNominal values, with the options' noise
// and latency: the session, its passes as robot poses, its cycle time, the
// latency; and the run itself (its estimate and prediction).
struct PlannedTrial {
  TrialSession trial;
  FixedBeamPlanRun run;
};
StatusOr<PlannedTrial> FixedBeamPlanned(const Scenario& cell, const FixedBeamTrialOptions& options,
                                        const FixedBeamPlanOptions& plan, std::mt19937_64* rng);

// One trial from its seed: RandomFixedBeamCell, then FixedBeamPlanned with
// the planner's default target, planning for the latency where it is above
// 0.
StatusOr<TrialSession> SimulateFixedBeamPlanTrial(const FixedBeamTrialOptions& options,
                                                  uint64_t seed);

}  // namespace beamcal

#endif  // BEAMCAL_BENCH_FIXED_BEAM_TRIAL_H_
