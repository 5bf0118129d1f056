// Costs of the joint estimate: one residual evaluation with and without
// Jacobians (point and edge), the whole estimate of a 30- and a
// 3,000-observation session, and its growth up to 100,000 observations
// (Google Benchmark fits the complexity; the issue asks for linear).
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <memory>
#include <random>

#include "bench/simulation.h"
#include "ceres/cost_function.h"
#include "estimator/joint_estimator.h"
#include "locate/locate.h"
#include "residuals/edge_error.h"
#include "residuals/point_error.h"
#include "sim/simulated_cell.h"
#include "sim/synthetic.h"

namespace beamcal {
namespace {

// Parameter blocks at the paper's truth.
struct Blocks {
  double q[4];
  double p[3];
  double t[3];
  double r[1] = {0.6};
  Blocks() {
    const Scenario s = PaperScenario();
    Eigen::Map<Eigen::Quaterniond>{q} = s.base_from_sensor.rotation;
    Eigen::Map<Eigen::Vector3d>{p} = s.base_from_sensor.translation;
    Eigen::Map<Eigen::Vector3d>{t} = s.tools[0].tcp_in_flange;
  }
};

void EvaluateCost(benchmark::State& state, const ceres::CostFunction& cost, double** parameters) {
  const bool jacobians = state.range(0) != 0;
  double residuals[3];
  double storage[3 * 11];
  double* jacobian_blocks[4] = {storage, storage + 12, storage + 21, storage + 30};
  for (auto _ : state) {
    cost.Evaluate(parameters, residuals, jacobians ? jacobian_blocks : nullptr);
    benchmark::DoNotOptimize(residuals);
  }
}

void BM_PointResidual(benchmark::State& state) {
  const Scenario s = PaperScenario();
  Blocks b;
  std::unique_ptr<ceres::CostFunction> cost(
      TcpPointError::Create(s.start_base_from_flange.rotation, s.start_base_from_flange.translation,
                            Eigen::Vector3d(0.1, 0.2, 40.3), Eigen::Vector3d::Constant(0.01)));
  double* parameters[] = {b.q, b.p, b.t};
  EvaluateCost(state, *cost, parameters);
}
BENCHMARK(BM_PointResidual)->Arg(0)->Arg(1)->ArgName("jacobians");

void BM_EdgeResidual(benchmark::State& state) {
  const Scenario s = PaperScenario();
  Blocks b;
  std::unique_ptr<ceres::CostFunction> cost(BeamEdgeError::Create(
      s.start_base_from_flange.rotation, s.start_base_from_flange.translation,
      SensorAxes{0.3, -0.2, 39.8, 0.0}, BeamLineAtDeg(45.0), 0.0, ScanAxis::kX, 0.01));
  double* parameters[] = {b.q, b.p, b.t, b.r};
  EvaluateCost(state, *cost, parameters);
}
BENCHMARK(BM_EdgeResidual)->Arg(0)->Arg(1)->ArgName("jacobians");

// The whole joint estimate (initialization, robust pass, inlier solve,
// observability, covariance) of general-motion sessions of n observations.
void BM_JointEstimate(benchmark::State& state) {
  std::mt19937_64 rng(7);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.poses = static_cast<int>(state.range(0));
  const Session session = MakeGeneralSession(s, g, &rng);
  const JointEstimatorOptions options;
  for (auto _ : state) {
    StatusOr<CalibrationResult> r = EstimateJoint(session, options);
    CHECK(r.ok()) << r.status().message();
    benchmark::DoNotOptimize(r);
  }
  state.SetComplexityN(state.range(0));
  state.counters["s_per_observation"] =  // Printed with its SI prefix.
      benchmark::Counter(
          static_cast<double>(state.range(0)),
          benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  // The process's peak so far (session included): run one size alone
  // (--benchmark_filter) for its own peak.
  rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  state.counters["peak_rss_MiB"] = static_cast<double>(usage.ru_maxrss) / 1024.0;
}
BENCHMARK(BM_JointEstimate)->Arg(30)->Arg(3000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_JointEstimate)
    ->RangeMultiplier(10)
    ->Range(100, 100000)
    ->Unit(benchmark::kMillisecond)
    ->Complexity(benchmark::oN)
    ->Iterations(2);
BENCHMARK(BM_JointEstimate)->Arg(1000000)->Unit(benchmark::kMillisecond)->Iterations(1);

// General motions (random rotations of up to 30 deg about the TCP, the TCP
// moved up to 10 mm per axis), each observation a simulated one-way locate
// (LocateTcp on the simulated cell, about 10 raw edges), until the session
// holds `num_edges` edges.
Session GeneralEdgeSession(int num_edges) {
  std::mt19937_64 rng(7);
  const Scenario s = RandomScenario(&rng);
  StatusOr<std::unique_ptr<SimulatedCell>> created =
      SimulatedCell::Create(s, SimulatedCellOptions(), &rng);
  CHECK(created.ok()) << created.status().message();
  SimulatedCell& cell = **created;
  Session session = s.SessionSkeleton();
  SetLocateNoise(false, LocateOptions(), &session);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Vector3d start_tcp = TrueTcpInSensor(s, s.start_base_from_flange);
  // The beam plane this far below the TCP's lowest place while the robot moves.
  const double clear_z = start_tcp.z() - 15.0;
  int edges = 0;
  for (int j = 0; edges < num_edges; ++j) {
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Eigen::Quaterniond rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(30.0 * kDegToRad * std::abs(u(rng)), axis)) *
        s.start_base_from_flange.rotation;
    const Eigen::Vector3d tcp = start_tcp + 10.0 * Eigen::Vector3d(u(rng), u(rng), u(rng));
    const Pose flange = FlangeForTcp(s, rotation, tcp);
    CHECK(cell.MoveAxes(SensorAxes{cell.Axes().x, cell.Axes().y, clear_z, 0.0}).ok());
    CHECK(cell.MoveFlange(flange).ok());
    CHECK(cell.MoveAxes(SensorAxes{tcp.x(), tcp.y(), clear_z, 0.0}).ok());
    LocateRequest request;
    request.expected_tcp_in_sensor = tcp;
    const LocateResult located = LocateTcp(&cell, cell.mounted_tool().radius, request);
    CHECK(located.ok()) << located.message;
    edges += static_cast<int>(located.edges.size());
    StatusOr<Observation> o =
        ObservationFromLocate(located, flange, "pose-" + std::to_string(j), s.tools[0].name, "");
    CHECK(o.ok()) << o.status().message();
    session.observations.push_back(std::move(*o));
  }
  return session;
}

// joint-edges on general sessions of n raw edges: its time and its peak
// memory (issue 16: 1,000,000 edges within 1 GiB, session included; run one
// size alone for its own peak).
void BM_JointEdgesEstimate(benchmark::State& state) {
  const Session session = GeneralEdgeSession(static_cast<int>(state.range(0)));
  JointEstimatorOptions options;
  options.measurements = MeasurementKind::kEdges;
  for (auto _ : state) {
    StatusOr<CalibrationResult> r = EstimateJoint(session, options);
    CHECK(r.ok()) << r.status().message();
    benchmark::DoNotOptimize(r);
  }
  state.counters["observations"] = static_cast<double>(session.observations.size());
  state.counters["s_per_edge"] = benchmark::Counter(
      static_cast<double>(state.range(0)),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  state.counters["peak_rss_MiB"] = static_cast<double>(usage.ru_maxrss) / 1024.0;
}
BENCHMARK(BM_JointEdgesEstimate)
    ->Arg(10000)
    ->Arg(100000)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);
BENCHMARK(BM_JointEdgesEstimate)->Arg(1000000)->Unit(benchmark::kMillisecond)->Iterations(1);

// The joint estimate of simulated paper-scenario sessions (the benchmark's
// "paper" scenario): located points and edges.
void BM_JointEstimatePaper(benchmark::State& state) {
  const StatusOr<TrialSession> trial = SimulateTrial(SimulationOptions());
  CHECK(trial.ok()) << trial.status().message();
  JointEstimatorOptions options;
  options.measurements = state.range(0) ? MeasurementKind::kEdges : MeasurementKind::kPoints;
  for (auto _ : state) {
    StatusOr<CalibrationResult> r = EstimateJoint(trial->session, options);
    CHECK(r.ok()) << r.status().message();
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_JointEstimatePaper)->Arg(0)->Arg(1)->ArgName("edges")->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace beamcal
