#include "bench/monte_carlo.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <thread>

#include "estimator/calibration_problem.h"
#include "estimator/closed_form.h"
#include "estimator/covariance.h"
#include "glog/logging.h"

namespace beamcal {
namespace {

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - lo) * (v[hi] - v[lo]);
}

double WrapDeg(double a) { return a - 360.0 * std::round(a / 360.0); }

// Error vector of the result against the truth in the order of its
// covariance labels: rotation (rad, in {B}), position, tool offsets, radii.
// An estimated edge lag and latency (the last labels) have no truth in the
// session: the vector stops before them, and the NEES is that of the
// marginal covariance.
bool ErrorVector(const CalibrationResult& r, const Session& session, Eigen::VectorXd* e) {
  const Truth& truth = *session.truth;
  size_t size = r.covariance_labels.size();
  while (size > 0 && (r.covariance_labels[size - 1] == "edge_lag" ||
                      r.covariance_labels[size - 1] == "latency_ms"))
    --size;
  e->resize(size);
  const Eigen::Vector3d rot = LogSO3(r.base_from_sensor.RotationMatrix() *
                                     truth.base_from_sensor.RotationMatrix().transpose());
  const Eigen::Vector3d dp = r.base_from_sensor.translation - truth.base_from_sensor.translation;
  for (size_t i = 0; i < size; ++i) {
    const std::string& label = r.covariance_labels[i];
    if (i < 3) {
      (*e)(i) = rot(i);
    } else if (i < 6) {
      (*e)(i) = dp(i - 3);
    } else {
      const size_t dot = label.rfind('.');
      const std::string tool = label.substr(0, dot), axis = label.substr(dot + 1);
      if (axis == "radius") {
        const Tool* t = session.FindTool(tool);
        double estimated = 0.0;
        for (const ToolResult& tr : r.tools)
          if (tr.name == tool && tr.radius) estimated = *tr.radius;
        (*e)(i) = estimated - t->radius;
        continue;
      }
      const Eigen::Vector3d* t = truth.Tool(tool);
      if (!t) return false;
      Eigen::Vector3d estimated = Eigen::Vector3d::Zero();
      for (const ToolResult& tr : r.tools)
        if (tr.name == tool) estimated = tr.offset;
      (*e)(i) = (estimated - *t)(axis == "x" ? 0 : axis == "y" ? 1 : 2);
    }
  }
  return true;
}

const std::vector<Method>& MethodsOf(const BenchScenario& scenario, const BenchOptions& options) {
  return scenario.methods.empty() ? options.methods : scenario.methods;
}

bool IsJoint(Method m) { return m == Method::kJoint || m == Method::kJointEdges; }

MeasurementKind KindOf(Method m) {
  return m == Method::kJointEdges ? MeasurementKind::kEdges : MeasurementKind::kPoints;
}

// One trial: the session from its seed, then every method on it.
std::vector<TrialRecord> RunTrial(const BenchScenario& scenario, int trial, uint64_t seed,
                                  const BenchOptions& options) {
  std::vector<TrialRecord> records;
  TrialRecord base;
  base.scenario = scenario.name;
  base.trial = trial;
  base.seed = seed;
  StatusOr<TrialSession> made = scenario.source(seed);
  if (!made.ok() || !made->session.truth) {
    for (Method m : MethodsOf(scenario, options)) {
      TrialRecord r = base;
      r.method = MethodName(m);
      r.error = made.ok() ? "the session has no truth" : "simulation: " + made.status().message();
      r.exit_code = made.ok() ? 2 : made.status().exit_code();
      records.push_back(r);
    }
    return records;
  }
  const Session& session = made->session;
  base.robot_poses = made->robot_poses;
  base.locates = made->locates;
  base.cycle_time_s = made->cycle_time_s;
  CalibrationParameters truth = TruthOf(session);
  if (scenario.estimate_latency) truth.latency_ms = made->latency_ms;
  const Truth& t = *session.truth;
  // The first unknown tool and its first observation (for t^B).
  const Tool* tool = nullptr;
  for (const Tool& candidate : session.tools)
    if (!candidate.offset && t.Tool(candidate.name)) {
      tool = &candidate;
      break;
    }
  Eigen::Quaterniond first_flange = Eigen::Quaterniond::Identity();
  if (tool)
    for (const Observation& o : session.observations)
      if (o.tool == tool->name) {
        first_flange = o.base_from_flange.rotation;
        break;
      }

  // The bound for each measurement kind, once.
  double bound[2] = {std::nan(""), std::nan("")};
  for (MeasurementKind kind : {MeasurementKind::kPoints, MeasurementKind::kEdges}) {
    ProblemOptions po = ProblemOptions::WithNoiseOf(session);
    po.measurements = kind;
    po.estimate_latency = scenario.estimate_latency;
    StatusOr<CramerRaoBound> crlb = ComputeCramerRaoBound(session, truth, po);
    if (crlb.ok() && tool && crlb->observability.complete())
      bound[kind == MeasurementKind::kEdges] = crlb->ToolRmse(tool->name);
  }

  for (Method m : MethodsOf(scenario, options)) {
    TrialRecord r = base;
    r.method = MethodName(m);
    r.crlb_tool_rmse_mm = bound[KindOf(m) == MeasurementKind::kEdges];
    EstimateOptions eo;
    eo.method = m;
    eo.joint.estimate_latency = scenario.estimate_latency && IsJoint(m);
    if (scenario.keep_algebraic_misfits)
      eo.max_algebraic_whitened_rms = std::numeric_limits<double>::max();
    ClosedFormStages stages;
    const bool closed_form = m == Method::kClosedForm || m == Method::kClosedFormHyper;
    const auto start = std::chrono::steady_clock::now();
    StatusOr<CalibrationResult> result = Estimate(session, eo, closed_form ? &stages : nullptr);
    r.time_us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
    if (!result.ok()) {
      const std::string& msg = result.status().message();
      r.error = msg.substr(0, msg.find('\n'));
      r.exit_code = result.status().exit_code();
      records.push_back(r);
      continue;
    }
    r.ok = true;
    r.outliers = static_cast<int>(result->residuals.outliers.size());
    if (tool) {
      for (const ToolResult& tr : result->tools)
        if (tr.name == tool->name) r.tool_error_mm = tr.offset - *t.Tool(tool->name);
      r.tool_error_norm_mm = r.tool_error_mm.norm();
      r.tool_error_in_base_mm = first_flange * r.tool_error_mm;
      for (const ToolStage& ts : stages.tools) {
        if (ts.tool != tool->name || ts.arcs.empty()) continue;
        const Eigen::Vector3d& t_true = *t.Tool(tool->name);
        r.has_stages = true;
        r.before_iteration_error_mm =
            ts.tcp_in_base_before - ts.arcs[ts.before_arc].reference_flange_rotation * t_true;
        r.after_iteration_error_mm =
            ts.tcp_in_base_after - ts.arcs[ts.final_arc].reference_flange_rotation * t_true;
      }
    }
    r.rot_error_deg =
        RotationErrorDeg(result->base_from_sensor.rotation, t.base_from_sensor.rotation);
    r.sensor_p_error_mm =
        (result->base_from_sensor.translation - t.base_from_sensor.translation).norm();
    const Eigen::Vector3d zxz_est = ZxzDegFromRotation(result->base_from_sensor.RotationMatrix());
    const Eigen::Vector3d zxz_true = ZxzDegFromRotation(t.base_from_sensor.RotationMatrix());
    for (int i = 0; i < 3; ++i) r.zxz_error_deg(i) = WrapDeg(zxz_est(i) - zxz_true(i));
    r.nees = std::nan("");
    Eigen::VectorXd e;
    const bool full =
        std::all_of(result->determined.begin(), result->determined.end(), [](bool d) { return d; });
    if (result->covariance.rows() > 0 && full && ErrorVector(*result, session, &e)) {
      const Eigen::LDLT<Eigen::MatrixXd> ldlt(result->covariance.topLeftCorner(e.size(), e.size()));
      if (ldlt.info() == Eigen::Success) {
        r.nees = e.dot(ldlt.solve(e));
        r.nees_dof = static_cast<int>(e.size());
      }
    }
    records.push_back(r);
  }
  return records;
}

}  // namespace

uint64_t TrialSeed(uint64_t base, const std::string& scenario, int trial) {
  uint64_t h = SplitMix64(base);
  for (char c : scenario) h = SplitMix64(h ^ static_cast<unsigned char>(c));
  return SplitMix64(h ^ static_cast<uint64_t>(trial));
}

CalibrationParameters TruthOf(const Session& session) {
  CalibrationParameters p = CalibrationParameters::FromSession(session);
  p.base_from_sensor = session.truth->base_from_sensor;
  for (size_t k = 0; k < session.tools.size(); ++k)
    if (const Eigen::Vector3d* t = session.truth->Tool(session.tools[k].name))
      p.tcp_in_flange[k] = *t;
  return p;
}

MethodSummary Summarize(const std::vector<TrialRecord>& records) {
  MethodSummary s;
  if (records.empty()) return s;
  s.scenario = records.front().scenario;
  s.method = records.front().method;
  std::vector<double> norms, times;
  double sum_sq = 0.0, sum_bound_sq = 0.0, sum_nees = 0.0, sum_rot = 0.0, sum_p = 0.0;
  int bounded = 0, with_nees = 0;
  for (const TrialRecord& r : records) {
    s.robot_poses += r.robot_poses;
    s.locates += r.locates;
    s.cycle_time_s += r.cycle_time_s;
    if (!r.ok) {
      ++s.failures;
      continue;
    }
    ++s.trials;
    norms.push_back(r.tool_error_norm_mm);
    times.push_back(r.time_us);
    sum_sq += r.tool_error_norm_mm * r.tool_error_norm_mm;
    s.mean_tool_mm += r.tool_error_norm_mm;
    s.rmse_tool_xyz_mm += r.tool_error_mm.cwiseAbs2();
    s.rmse_tool_in_base_mm += r.tool_error_in_base_mm.cwiseAbs2();
    sum_rot += r.rot_error_deg * r.rot_error_deg;
    sum_p += r.sensor_p_error_mm * r.sensor_p_error_mm;
    s.mean_zxz_error_deg += r.zxz_error_deg;
    s.rmse_zxz_error_deg += r.zxz_error_deg.cwiseAbs2();
    if (r.has_stages) {
      ++s.stage_trials;
      s.mean_abs_before_mm += r.before_iteration_error_mm.cwiseAbs();
      s.rmse_before_mm += r.before_iteration_error_mm.cwiseAbs2();
      s.mean_abs_after_mm += r.after_iteration_error_mm.cwiseAbs();
      s.rmse_after_mm += r.after_iteration_error_mm.cwiseAbs2();
    }
    if (std::isfinite(r.crlb_tool_rmse_mm)) {
      sum_bound_sq += r.crlb_tool_rmse_mm * r.crlb_tool_rmse_mm;
      ++bounded;
    }
    if (std::isfinite(r.nees)) {
      sum_nees += r.nees;
      s.nees_dof += r.nees_dof;
      ++with_nees;
    }
  }
  const double n_all = static_cast<double>(records.size());
  s.robot_poses /= n_all;
  s.locates /= n_all;
  s.cycle_time_s /= n_all;
  if (s.trials == 0) {
    // No answers: every metric is missing (printed '-', an empty CSV field), not zero.
    const double nan = std::nan("");
    const Eigen::Vector3d nan3 = Eigen::Vector3d::Constant(nan);
    s.rmse_tool_mm = s.mean_tool_mm = s.p95_tool_mm = s.max_tool_mm = s.rmse_rot_deg =
        s.rmse_sensor_p_mm = s.crlb_rmse_tool_mm = s.ratio_to_bound = s.nees_mean = s.nees_dof =
            s.median_time_us = nan;
    s.rmse_tool_xyz_mm = s.rmse_tool_in_base_mm = s.mean_zxz_error_deg = s.rmse_zxz_error_deg =
        nan3;
    return s;
  }
  const double n = s.trials;
  s.rmse_tool_mm = std::sqrt(sum_sq / n);
  s.mean_tool_mm /= n;
  s.p95_tool_mm = Percentile(norms, 0.95);
  s.max_tool_mm = *std::max_element(norms.begin(), norms.end());
  s.rmse_tool_xyz_mm = (s.rmse_tool_xyz_mm / n).cwiseSqrt();
  s.rmse_tool_in_base_mm = (s.rmse_tool_in_base_mm / n).cwiseSqrt();
  s.rmse_rot_deg = std::sqrt(sum_rot / n);
  s.rmse_sensor_p_mm = std::sqrt(sum_p / n);
  s.mean_zxz_error_deg /= n;
  s.rmse_zxz_error_deg = (s.rmse_zxz_error_deg / n).cwiseSqrt();
  if (s.stage_trials > 0) {
    s.mean_abs_before_mm /= s.stage_trials;
    s.rmse_before_mm = (s.rmse_before_mm / s.stage_trials).cwiseSqrt();
    s.mean_abs_after_mm /= s.stage_trials;
    s.rmse_after_mm = (s.rmse_after_mm / s.stage_trials).cwiseSqrt();
  }
  s.crlb_rmse_tool_mm = bounded ? std::sqrt(sum_bound_sq / bounded) : std::nan("");
  s.ratio_to_bound = s.rmse_tool_mm / s.crlb_rmse_tool_mm;
  s.nees_mean = with_nees ? sum_nees / with_nees : std::nan("");
  s.nees_dof = with_nees ? s.nees_dof / with_nees : std::nan("");
  s.median_time_us = Percentile(times, 0.5);
  return s;
}

BenchResult RunBench(const std::vector<BenchScenario>& scenarios, const BenchOptions& options) {
  BEAMCAL_CHECK_OPTIONS(options);
  // Work items: (scenario, trial), in scenario order.
  std::vector<std::pair<int, int>> items;
  for (size_t i = 0; i < scenarios.size(); ++i) {
    const int n = scenarios[i].trials > 0 ? scenarios[i].trials : options.trials;
    for (int t = 0; t < n; ++t) items.emplace_back(static_cast<int>(i), t);
  }
  const int total = static_cast<int>(items.size());
  std::vector<std::vector<TrialRecord>> by_item(total);
  std::atomic<int> next{0};
  std::atomic<int> done{0};
  std::mutex progress_mutex;
  auto work = [&]() {
    for (int item = next++; item < total; item = next++) {
      const BenchScenario& scenario = scenarios[items[item].first];
      const int trial = items[item].second;
      by_item[item] =
          RunTrial(scenario, trial, TrialSeed(options.seed, scenario.name, trial), options);
      const int finished = ++done;
      if (options.progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        options.progress(finished, total);
      }
    }
  };
  const int threads =
      std::max(1, std::min(total, options.threads > 0
                                      ? options.threads
                                      : static_cast<int>(std::thread::hardware_concurrency())));
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();

  BenchResult result;
  for (auto& records : by_item)
    result.trials.insert(result.trials.end(), records.begin(), records.end());
  for (const BenchScenario& scenario : scenarios) {
    for (Method m : MethodsOf(scenario, options)) {
      std::vector<TrialRecord> subset;
      for (const TrialRecord& r : result.trials)
        if (r.scenario == scenario.name && r.method == MethodName(m)) subset.push_back(r);
      result.summary.push_back(Summarize(subset));
    }
  }
  return result;
}

}  // namespace beamcal
