// beamcal_session_dump: what the adaptive procedure makes of fixed seeds,
// bit for bit: per simulated run a hash of its session (every pose, located
// TCP, edge and axis value) and one of what the planner reported (its steps'
// predictions, final estimate and predicted covariance), one line per run.
// Two builds' dumps compared with diff show whether a change of the
// planner's or the simulator's internals (issue 16's speed work) leaves the
// sessions it makes exactly as they were; the bench's tables only show them
// to the digits they print.
//
// Usage: beamcal_session_dump [runs per scenario, default 50]
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "bench/simulation.h"

namespace beamcal {
namespace {

// FNV-1a over the bytes of the values fed to it.
class Hash {
 public:
  void Add(double v) { Bytes(&v, sizeof(v)); }
  void Add(int v) { Bytes(&v, sizeof(v)); }
  void Add(bool v) { Add(v ? 1 : 0); }
  void Add(const std::string& s) { Bytes(s.data(), s.size()); }
  template <typename Derived>
  void Add(const Eigen::DenseBase<Derived>& m) {
    for (Eigen::Index i = 0; i < m.size(); ++i) Add(static_cast<double>(m.derived()(i)));
  }
  void Add(const Pose& p) {
    Add(p.rotation.coeffs());
    Add(p.translation);
  }
  void Add(const SensorAxes& q) {
    Add(q.x);
    Add(q.y);
    Add(q.z);
    Add(q.theta_deg);
  }
  uint64_t value() const { return h_; }

 private:
  void Bytes(const void* data, size_t size) {
    const unsigned char* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < size; ++i) h_ = (h_ ^ p[i]) * 1099511628211ull;
  }
  uint64_t h_ = 1469598103934665603ull;
};

uint64_t SessionHash(const Session& s) {
  Hash h;
  for (const Observation& o : s.observations) {
    h.Add(o.id);
    h.Add(o.tool);
    h.Add(o.stage);
    h.Add(o.base_from_flange);
    h.Add(o.axes.has_value());
    if (o.axes) h.Add(*o.axes);
    h.Add(o.tcp_in_sensor.has_value());
    if (o.tcp_in_sensor) h.Add(*o.tcp_in_sensor);
    for (const Edge& e : o.edges) {
      h.Add(e.beam);
      h.Add(e.blocked);
      h.Add(e.axes);
      h.Add(static_cast<int>(e.scan));
    }
  }
  return h.value();
}

uint64_t PlannerHash(const ProcedureResult& r) {
  Hash h;
  for (const ExecutedStep& step : r.steps) {
    h.Add(static_cast<int>(step.kind));
    h.Add(step.flange);
    h.Add(step.axes);
    h.Add(step.predicted_tcp);
    h.Add(step.predicted_sigma);
    h.Add(step.predicted_tool_p95_mm);
  }
  h.Add(r.estimate.base_from_sensor);
  for (const Eigen::Vector3d& t : r.estimate.tcp_in_flange) h.Add(t);
  h.Add(r.predicted_covariance);
  h.Add(r.predicted_tool_p95_mm);
  h.Add(r.cycle_time_s);
  return h.value();
}

}  // namespace
}  // namespace beamcal

int main(int argc, char** argv) {
  using namespace beamcal;
  const int n = argc > 1 ? std::atoi(argv[1]) : 50;
  // The bench's scenarios of the paper procedure and the minimal plan.
  struct Variant {
    const char* name;
    const char* cell;
    PlanKind plan;
    double sigma_edge;
    double spurious;
    bool robot_noise;
  };
  const Variant variants[] = {
      {"paper", "paper", PlanKind::kPaper, 0.01, 0.0, false},
      {"noise-0.003", "paper", PlanKind::kPaper, 0.003, 0.0, false},
      {"noise-0.03", "paper", PlanKind::kPaper, 0.03, 0.0, false},
      {"random", "random", PlanKind::kPaper, 0.01, 0.0, false},
      {"random-minimal", "random", PlanKind::kMinimal, 0.01, 0.0, false},
      {"spurious", "paper", PlanKind::kPaper, 0.01, 0.05, false},
      {"robot-noise", "paper", PlanKind::kPaper, 0.01, 0.0, true},
      {"robot-noise-minimal", "paper", PlanKind::kMinimal, 0.01, 0.0, true},
  };
  for (const Variant& v : variants) {
    for (int i = 0; i < n; ++i) {
      SimulationOptions o;
      o.scenario = v.cell;
      o.seed = 5000 + i;
      o.sigma_edge = v.sigma_edge;
      o.procedure.plan = v.plan;
      o.cell.spurious_probability = v.spurious;
      if (v.robot_noise) {
        o.cell.robot_repeatability_mm = 0.02;
        o.cell.robot_repeatability_deg = 0.005;
      }
      const StatusOr<SimulationRun> run = Simulate(o);
      if (!run.ok()) {
        std::printf("%s/%d setup failed\n", v.name, i);
        continue;
      }
      std::printf("%s/%d status %d observations %zu session %016llx planner %016llx\n", v.name, i,
                  static_cast<int>(run->procedure.status.code()),
                  run->procedure.session.observations.size(),
                  static_cast<unsigned long long>(SessionHash(run->procedure.session)),
                  static_cast<unsigned long long>(PlannerHash(run->procedure)));
    }
  }
  return 0;
}
