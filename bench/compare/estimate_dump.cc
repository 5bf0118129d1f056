// beamcal_estimate_dump: the joint estimates (joint and joint-edges) of a
// fixed set of simulated sessions, every number at full precision, one line
// per session and method. Two builds' dumps compared by
// scripts/compare_estimates.py show whether a change of the estimator's
// internals (issue 16's speed work) leaves its results unchanged.
//
// Usage: beamcal_estimate_dump [sessions per scenario, default 100]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "bench/simulation.h"
#include "estimator/joint_estimator.h"
#include "sim/synthetic.h"

namespace beamcal {
namespace {

void Dump(const std::string& name, const Session& session, MeasurementKind kind) {
  JointEstimatorOptions options;
  options.measurements = kind;
  const StatusOr<CalibrationResult> r = EstimateJoint(session, options);
  std::printf("%s %s", name.c_str(), kind == MeasurementKind::kEdges ? "edges" : "points");
  if (!r.ok()) {
    std::printf(" status %d\n", static_cast<int>(r.status().code()));
    return;
  }
  const Eigen::Quaterniond& q = r->base_from_sensor.rotation;
  const Eigen::Vector3d& p = r->base_from_sensor.translation;
  std::printf(" ok q %.17g %.17g %.17g %.17g p %.17g %.17g %.17g", q.x(), q.y(), q.z(), q.w(),
              p.x(), p.y(), p.z());
  for (const ToolResult& t : r->tools)
    std::printf(" t %.17g %.17g %.17g", t.offset.x(), t.offset.y(), t.offset.z());
  std::printf(" sd");
  for (int i = 0; i < r->covariance.rows(); ++i)
    std::printf(" %.17g", std::sqrt(std::max(0.0, r->covariance(i, i))));
  std::printf(" outliers %zu rank %d iterations %d\n", r->residuals.outliers.size(), r->rank,
              r->iterations);
}

}  // namespace
}  // namespace beamcal

int main(int argc, char** argv) {
  using namespace beamcal;
  const int n = argc > 1 ? std::atoi(argv[1]) : 100;
  // The paper's cell and random cells; droplets (outliers for the robust
  // pass), 3 ms beam latency (the edge lag), the noise left to estimate.
  for (const char* variant_name : {"paper", "random", "spurious", "latency", "unknown-noise"}) {
    const std::string variant = variant_name;
    for (int i = 0; i < n; ++i) {
      SimulationOptions s;
      s.scenario = variant == "random" ? "random" : "paper";
      s.seed = 1000 + i;
      if (variant == "spurious") s.cell.spurious_probability = 0.05;
      if (variant == "latency") s.cell.latency_s = 0.003;
      StatusOr<TrialSession> trial = SimulateTrial(s);
      const std::string name = variant + "/" + std::to_string(i);
      if (!trial.ok()) {
        std::printf("%s simulation failed\n", name.c_str());
        continue;
      }
      if (variant == "unknown-noise") {
        trial->session.sensor.sigma_edge.reset();
        trial->session.sensor.sigma_tcp.reset();
        trial->session.sensor.sigma_tcp_xyz.reset();
      }
      Dump(name, trial->session, MeasurementKind::kPoints);
      Dump(name, trial->session, MeasurementKind::kEdges);
    }
  }
  // General motions (located TCPs only), 6 to 40 poses.
  std::mt19937_64 rng(11);
  for (int i = 0; i < n; ++i) {
    const Scenario s = RandomScenario(&rng);
    GeneralMotionOptions g;
    g.poses = 6 + i % 35;
    Dump("general/" + std::to_string(i), MakeGeneralSession(s, g, &rng), MeasurementKind::kPoints);
  }
  return 0;
}
