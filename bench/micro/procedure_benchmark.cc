// Cost of one simulated paper session: the adaptive procedure (the planner's
// update after every locate, its predictions) with the simulated locates, as
// every trial of `beamcal bench --scenario=paper` makes it before the methods
// run (issue 16: 50,000 trials in 60 s on 2 cores leaves about 2.4 ms of CPU
// per trial for all of it). Seeds cycle over 64 sessions. Counters: locates
// per session.
#include <benchmark/benchmark.h>

#include "bench/simulation.h"
#include "glog/logging.h"

namespace beamcal {
namespace {

void BM_SimulatePaperSession(benchmark::State& state) {
  double locates = 0.0;
  uint64_t seed = 0;
  for (auto _ : state) {
    SimulationOptions options;
    options.seed = 1 + seed++ % 64;
    const StatusOr<TrialSession> trial = SimulateTrial(options);
    if (!trial.ok()) {
      state.SkipWithError(trial.status().message().c_str());
      break;
    }
    locates += trial->locates;
    benchmark::DoNotOptimize(trial->session.observations.data());
  }
  state.counters["locates"] = locates / static_cast<double>(state.iterations());
}
BENCHMARK(BM_SimulatePaperSession)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace beamcal
