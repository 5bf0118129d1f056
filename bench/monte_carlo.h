// Monte Carlo comparison of the estimation methods on simulated sessions
// (DESIGN.md, "Benchmark"): the same sessions go to every method; errors,
// the Cramer-Rao bound, covariance consistency and time are recorded per
// trial and summarised per scenario and method.
#ifndef BEAMCAL_BENCH_MONTE_CARLO_H_
#define BEAMCAL_BENCH_MONTE_CARLO_H_

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/option_check.h"
#include "core/session.h"
#include "core/status.h"
#include "estimator/calibration_problem.h"
#include "estimator/estimate.h"

namespace beamcal {

// One simulated calibration: the session (with truth) and what it cost.
struct TrialSession {
  Session session;
  int robot_poses = 0;
  int locates = 0;
  double cycle_time_s = 0.0;
  // The cell's latency of latched edges, ms (fixed-beam units): the truth
  // the bound is taken at.
  double latency_ms = 0.0;
};

// Makes the session of one trial from that trial's seed; must be
// deterministic in the seed and safe to call from several threads.
using SessionSource = std::function<StatusOr<TrialSession>(uint64_t seed)>;

struct BenchScenario {
  std::string name;  // "paper", "random", "noise-0.003", "spurious", ...
  SessionSource source;
  double sigma_edge = 0.01;     // For the ratio-versus-noise plot.
  int trials = 0;               // 0: BenchOptions::trials.
  std::vector<Method> methods;  // Empty: BenchOptions::methods.
  // The joint methods (and the bound) estimate the latched edges' latency.
  bool estimate_latency = false;
  // Algebraic estimates are kept where their fit misfits the declared noise
  // (refused otherwise): to show a method's bias, e.g. the classic method's
  // under a latency it does not model.
  bool keep_algebraic_misfits = false;
};

struct BenchOptions {
  int trials = 100;  // Per scenario.
  uint64_t seed = 1;
  int threads = 0;  // 0: all cores.
  std::vector<Method> methods = {Method::kClosedForm, Method::kClosedFormHyper, Method::kLinear,
                                 Method::kJoint, Method::kJointEdges};
  // Called after each finished trial (from worker threads, one at a time).
  std::function<void(int done, int total)> progress;

  Status Check() const {
    return OptionCheck("BenchOptions")
        .Greater("trials", trials, 0)
        .AtLeast("threads", threads, 0)
        .That(!methods.empty(), "methods", "must not be empty");
  }
};

struct TrialRecord {
  std::string scenario;
  std::string method;
  int trial = 0;
  uint64_t seed = 0;
  bool ok = false;
  std::string error;  // When !ok: the first line of the status message.
  int exit_code = 0;
  // Errors against the truth (estimate - truth) of the first unknown tool.
  Eigen::Vector3d tool_error_mm = Eigen::Vector3d::Zero();
  double tool_error_norm_mm = 0.0;
  // The paper's t^B = R_F t at the first observation (Table III).
  Eigen::Vector3d tool_error_in_base_mm = Eigen::Vector3d::Zero();
  // Closed forms only: the error of t^B before the iteration (at the first
  // arc's orientation) and after it (at the final arc's), Table III.
  bool has_stages = false;
  Eigen::Vector3d before_iteration_error_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d after_iteration_error_mm = Eigen::Vector3d::Zero();
  double rot_error_deg = 0.0;
  double sensor_p_error_mm = 0.0;
  Eigen::Vector3d zxz_error_deg = Eigen::Vector3d::Zero();  // Table II.
  // Cramer-Rao bound of this session for the method's measurements:
  // sqrt(trace) of the tool block, mm.
  double crlb_tool_rmse_mm = 0.0;
  // e^T C^-1 e over the estimated unknowns with the reported covariance C
  // (NaN for methods without one) and its degrees of freedom.
  double nees = 0.0;
  int nees_dof = 0;
  double time_us = 0.0;
  int outliers = 0;
  int robot_poses = 0;
  int locates = 0;
  double cycle_time_s = 0.0;
};

struct MethodSummary {
  std::string scenario;
  std::string method;
  int trials = 0;
  int failures = 0;
  double rmse_tool_mm = 0.0;
  double mean_tool_mm = 0.0;
  double p95_tool_mm = 0.0;
  double max_tool_mm = 0.0;
  Eigen::Vector3d rmse_tool_xyz_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rmse_tool_in_base_mm = Eigen::Vector3d::Zero();
  double rmse_rot_deg = 0.0;
  double rmse_sensor_p_mm = 0.0;
  Eigen::Vector3d mean_zxz_error_deg = Eigen::Vector3d::Zero();
  Eigen::Vector3d rmse_zxz_error_deg = Eigen::Vector3d::Zero();
  // Closed forms: mean absolute and RMS t^B error before and after iteration.
  int stage_trials = 0;
  Eigen::Vector3d mean_abs_before_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rmse_before_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d mean_abs_after_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rmse_after_mm = Eigen::Vector3d::Zero();
  double crlb_rmse_tool_mm = 0.0;  // sqrt(mean trace) over the trials.
  double ratio_to_bound = 0.0;     // rmse_tool_mm / crlb_rmse_tool_mm.
  double nees_mean = 0.0;          // NaN without covariance.
  double nees_dof = 0.0;
  double median_time_us = 0.0;
  double robot_poses = 0.0;  // Means over the trials.
  double locates = 0.0;
  double cycle_time_s = 0.0;
};

struct BenchResult {
  std::vector<TrialRecord> trials;     // Scenario, then trial, then method order.
  std::vector<MethodSummary> summary;  // Scenario, then method order.
};

// `options` must pass Check() (the caller checks them first).
BenchResult RunBench(const std::vector<BenchScenario>& scenarios, const BenchOptions& options);

// The summary of the successful records among `records` (one scenario and
// method); failures are counted.
MethodSummary Summarize(const std::vector<TrialRecord>& records);

// The estimator parameters of a session's truth (reference tools at their
// given offset).
CalibrationParameters TruthOf(const Session& session);

// Seed of trial `trial` of scenario `scenario` (SplitMix64 of both).
uint64_t TrialSeed(uint64_t base, const std::string& scenario, int trial);

}  // namespace beamcal

#endif  // BEAMCAL_BENCH_MONTE_CARLO_H_
