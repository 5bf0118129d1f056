// Writes a large session for the size measurements of docs/RELIABILITY.md.
//   make_large_session points N SEED OUT   N located TCPs of the paper's cell
//                                          (sim/synthetic.h, sigma 0.01 mm)
//   make_large_session edges N SEED OUT    N observations with edges: the
//                                          observations of simulated paper
//                                          sessions (bench/simulation.h), one
//                                          seed after another, with unique ids
// Built and run by scripts/make_large_session.sh.
#include <cstdlib>
#include <iostream>
#include <random>
#include <string>

#include "bench/simulation.h"
#include "core/session_io.h"
#include "sim/scenario.h"
#include "sim/synthetic.h"

namespace beamcal {
namespace {

StatusOr<Session> PointSession(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  GeneralMotionOptions options;
  options.poses = n;
  return MakeGeneralSession(PaperScenario(), options, &rng);
}

// The paper's cell is the same for every seed, so observations of
// different runs are observations of one cell with independent noise.
StatusOr<Session> EdgeSession(int n, uint64_t seed) {
  Session session;
  for (uint64_t run = 0; static_cast<int>(session.observations.size()) < n; ++run) {
    SimulationOptions options;
    options.seed = seed + run;
    StatusOr<TrialSession> trial = SimulateTrial(options);
    if (!trial.ok()) return trial.status();
    Session& one = trial->session;
    if (run == 0) {
      session = one;
      session.observations.clear();
    }
    for (Observation& o : one.observations) {
      if (static_cast<int>(session.observations.size()) == n) break;
      o.id = "run" + std::to_string(run) + "-" + o.id;
      session.observations.push_back(std::move(o));
    }
  }
  return session;
}

}  // namespace
}  // namespace beamcal

int main(int argc, char** argv) {
  const std::string kind = argc == 5 ? argv[1] : "";
  if (kind != "points" && kind != "edges") {
    std::cerr << "usage: make_large_session points|edges N SEED OUT\n";
    return 2;
  }
  const int n = std::atoi(argv[2]);
  const uint64_t seed = std::strtoull(argv[3], nullptr, 10);
  if (n < 1) {
    std::cerr << "make_large_session: N must be at least 1\n";
    return 2;
  }
  const beamcal::StatusOr<beamcal::Session> session =
      kind == "points" ? beamcal::PointSession(n, seed) : beamcal::EdgeSession(n, seed);
  if (!session.ok()) {
    std::cerr << "make_large_session: " << session.status().message() << "\n";
    return 1;
  }
  const beamcal::Status written = beamcal::WriteSessionFile(*session, argv[4]);
  if (!written.ok()) {
    std::cerr << "make_large_session: " << written.message() << "\n";
    return 1;
  }
  std::cout << "wrote " << argv[4] << " (" << session->observations.size() << " observations)\n";
  return 0;
}
