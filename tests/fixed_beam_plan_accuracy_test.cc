// The fixed-beam planner against the standard search pattern (issue 15,
// "the shortest pass sequence reaches tool p95 <= 0.05 mm with fewer passes
// than the standard pattern"): over random fork cells, the adaptive plan
// (seed at nominal values off the truth, replanned at the estimate) and the
// standard pattern on the same cells, both with the joint estimate; the
// pass counts, cycle times and the p95 of |dt - t_true| of both, and the
// plan's predicted p95 beside its achieved one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <random>
#include <vector>

#include "bench/fixed_beam_trial.h"
#include "estimator/joint_estimator.h"
#include "motions/fixed_beam_plan.h"
#include "motions/fixed_beam_run.h"
#include "sim/fixed_beam_cell.h"

namespace beamcal {
namespace {

double P95(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(std::ceil(0.95 * v.size())) - 1];
}

double Mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return s / v.size();
}

double Max(const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); }

struct Tally {
  std::vector<double> error_mm, passes, cycle_s, predicted_mm;
};

// The standard pattern and the plan on the same `cells` random forks (the
// latency estimated by both where plan_options says so).
struct Comparison {
  Tally standard, plan;
  std::vector<double> latency_error_ms;
  int failed = 0, unreached = 0;
};

void Compare(int cells, uint64_t seed, const FixedBeamTrialOptions& trial,
             const FixedBeamPlanOptions& plan_options, Comparison* out) {
  JointEstimatorOptions joint;
  joint.measurements = MeasurementKind::kEdges;
  joint.estimate_latency = plan_options.estimate_latency;
  std::mt19937_64 rng(seed);
  for (int i = 0; i < cells; ++i) {
    const Scenario cell = RandomFixedBeamCell(trial.SigmaEdgeMm(), &rng);
    const Eigen::Vector3d& t = cell.tools[0].tcp_in_flange;

    std::mt19937_64 standard_draws(rng());
    const StatusOr<TrialSession> search = FixedBeamSearch(cell, trial, &standard_draws);
    ASSERT_TRUE(search.ok()) << search.status().message();
    const StatusOr<CalibrationResult> estimate = EstimateJoint(search->session, joint);
    EXPECT_TRUE(estimate.ok()) << "cell " << i << ": " << estimate.status().message();
    if (estimate.ok()) {
      out->standard.error_mm.push_back((estimate->tools[0].offset - t).norm());
      out->standard.passes.push_back(search->robot_poses);
      out->standard.cycle_s.push_back(search->cycle_time_s);
    }

    std::mt19937_64 plan_draws(rng());
    const StatusOr<PlannedTrial> planned = FixedBeamPlanned(cell, trial, plan_options, &plan_draws);
    EXPECT_TRUE(planned.ok()) << "cell " << i << ": " << planned.status().message();
    if (!planned.ok()) {
      ++out->failed;
      continue;
    }
    const FixedBeamPlanRun& run = planned->run;
    out->plan.error_mm.push_back((run.estimate.tcp_in_flange[0] - t).norm());
    out->plan.passes.push_back(run.passes);
    out->plan.cycle_s.push_back(run.cycle_time_s);
    if (plan_options.estimate_latency)
      out->latency_error_ms.push_back(std::abs(run.estimate.latency_ms - trial.latency_ms));
    // A run whose estimate leaves an unknown undetermined after max_passes
    // predicts nothing (infinite).
    if (run.reached)
      out->plan.predicted_mm.push_back(run.predicted_p95_mm);
    else
      ++out->unreached;
  }
}

// Prints both and checks the plan: no failure, at most 1% of runs short
// of the target at max_passes (the estimate's analysis still calling a
// direction undetermined: 1 of the 1000 without latency), the achieved p95
// at most the target, fewer passes than the pattern.
void Report(const char* what, int cells, const FixedBeamPlanOptions& plan_options,
            const Comparison& c) {
  ASSERT_GT(c.plan.error_mm.size(), 0u);
  ASSERT_GT(c.standard.error_mm.size(), 0u);
  const Tally& s = c.standard;
  const Tally& p = c.plan;
  std::cout << what << ", over " << cells
            << " random forks: tool error p95, passes mean/max, cycle time mean/max:\n"
            << "  standard pattern: " << P95(s.error_mm) << " mm, " << Mean(s.passes) << "/"
            << Max(s.passes) << ", " << Mean(s.cycle_s) << "/" << Max(s.cycle_s) << " s\n"
            << "  plan (target " << plan_options.target_mm << " mm): " << P95(p.error_mm)
            << " mm achieved, predicted (reached runs) mean " << Mean(p.predicted_mm) << " max "
            << Max(p.predicted_mm) << " mm; " << Mean(p.passes) << "/" << Max(p.passes) << ", "
            << Mean(p.cycle_s) << "/" << Max(p.cycle_s) << " s; failed " << c.failed
            << ", target not reached " << c.unreached;
  if (!c.latency_error_ms.empty())
    std::cout << "; latency error p95 " << P95(c.latency_error_ms) << " ms";
  std::cout << "\n";
  EXPECT_EQ(c.failed, 0);
  EXPECT_LE(c.unreached, cells / 100);
  EXPECT_LE(P95(p.error_mm), plan_options.target_mm);
  EXPECT_LT(Mean(p.passes), Mean(s.passes));
}

// N = 1000 cells (about 10 s on one core). The achieved p95 is the 950th
// of 1000 errors: if the errors' true p95 were at the target, the count
// above it would be Binomial(1000, 0.05), 50 +- 6.9; the plan stops where a
// cell's predicted p95 is at most the target and aims at 85% of it, where
// (|dt| about a 3-dof Gaussian, p95 = 2.8 sigma, so 0.05 mm is 3.3 sigma or
// more) about 1.5% of cells exceed it, 15 +- 3.8 expected against the 50
// allowed: the gate fails only for a plan that misses its aim.
TEST(FixedBeamPlanAccuracyTest, PlanReachesTheTargetWithFewerPassesThanTheStandardPattern) {
  constexpr int kCells = 1000;
  const FixedBeamTrialOptions trial;  // 100 mm/s, 0.1 ms jitter: sigma_edge 0.01 mm.
  const FixedBeamPlanOptions plan_options;
  Comparison c;
  ASSERT_NO_FATAL_FAILURE(Compare(kCells, 2015, trial, plan_options, &c));
  Report("without latency", kCells, plan_options, c);
}

// With 3 ms latency at 100 mm/s (0.3 mm along every path, 30 sigma), the
// latency estimated by both: the plan (its seed's first orientation
// crossing both ways) still reaches the target with fewer passes. 1000
// cells (about 7 s), the tolerance as above.
TEST(FixedBeamPlanAccuracyTest, PlanEstimatesTheLatencyWithFewerPassesThanTheStandardPattern) {
  constexpr int kCells = 1000;
  FixedBeamTrialOptions trial;
  trial.latency_ms = 3.0;
  FixedBeamPlanOptions plan_options;
  plan_options.estimate_latency = true;
  Comparison c;
  ASSERT_NO_FATAL_FAILURE(Compare(kCells, 2016, trial, plan_options, &c));
  Report("with 3 ms latency estimated", kCells, plan_options, c);
}

}  // namespace
}  // namespace beamcal
