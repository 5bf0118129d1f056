// Accuracy of the joint estimate on fixed-beam units (issue 15): over Monte
// Carlo sessions of random forks with the latency estimated, the tool error
// against the Cramer-Rao bound and the NEES against its dof; the classic
// method's bias under the latency beside it.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <memory>

#include "bench/fixed_beam_trial.h"
#include "estimator/fixed_beam_classic.h"
#include "tests/accuracy_util.h"

namespace beamcal {
namespace {

// The bench's fixed-beam trials: random forks, the search pattern at 100
// mm/s with 3 ms latency; timing jitter only, each latch N(0, 0.1 ms) late,
// N(0, 0.01 mm) along the path: the noise the model whitens (declared).
FixedBeamTrialOptions TrialOptions() {
  FixedBeamTrialOptions options;
  options.latency_ms = 3.0;
  return options;
}

Scenario RandomFork(std::mt19937_64* rng) {
  return RandomFixedBeamCell(TrialOptions().SigmaEdgeMm(), rng);
}

Session SearchSession(Scenario* cell, std::mt19937_64* rng) {
  StatusOr<TrialSession> trial = FixedBeamSearch(*cell, TrialOptions(), rng);
  EXPECT_TRUE(trial.ok()) << trial.status().message();
  return trial->session;
}

// 1000 sessions: the mean of |dt|^2 / trace(CRLB_t) has a standard error
// of about sqrt(2 / 3 / 1000) = 2.6% (a chi-square of about 3 dof over its
// mean), so 5% is two of them; the mean NEES of 10 unknowns one of
// sqrt(2 * 10 / 1000) / 10 = 1.4%, inside 15% with room for the model's
// first-order noise along the path.
TEST(FixedBeamAccuracyTest, JointIsEfficientAndHonestWithTheLatencyEstimated) {
  JointEstimatorOptions options;
  options.estimate_latency = true;
  const Accuracy a =
      MonteCarloOver(1000, 15, RandomFork, SearchSession, options, TrialOptions().latency_ms);
  std::cout << "fixed-beam joint over " << a.sessions << " sessions: mean |dt|^2/CRLB "
            << a.mean_ratio_to_bound << ", mean NEES " << a.mean_nees << " (dof 10), RMSE "
            << a.rmse_mm << " mm against the bound's " << a.bound_rmse_mm << " mm\n";
  EXPECT_EQ(a.sessions, 1000);
  EXPECT_NEAR(a.mean_ratio_to_bound, 1.0, 0.05);
  EXPECT_NEAR(a.mean_nees, 10.0, 1.5);
}

// The robot's path repeatability at every latch (0.02 mm per axis of {B},
// as large as the timing noise along the path and larger across it),
// declared as robot.sigma_p: the model carries it per latch. 300 sessions:
// the mean of |dt|^2 / trace(CRLB_t) has a standard error of about
// sqrt(2 / 3 / 300) = 4.7%, so 3 of them is 14%; the mean NEES of 10
// unknowns one of sqrt(2 * 10 / 300) / 10 = 2.6%, inside 15%.
TEST(FixedBeamAccuracyTest, JointIsEfficientAndHonestWithThePathNoiseDeclared) {
  FixedBeamTrialOptions trial = TrialOptions();
  trial.path_mm = 0.02;
  JointEstimatorOptions options;
  options.estimate_latency = true;
  const Accuracy a = MonteCarloOver(
      300, 17, RandomFork,
      [&](Scenario* cell, std::mt19937_64* rng) {
        StatusOr<TrialSession> t = FixedBeamSearch(*cell, trial, rng);
        EXPECT_TRUE(t.ok()) << t.status().message();
        return t->session;
      },
      options, trial.latency_ms);
  std::cout << "fixed-beam joint with path noise " << trial.path_mm << " mm over " << a.sessions
            << " sessions: mean |dt|^2/CRLB " << a.mean_ratio_to_bound << ", mean NEES "
            << a.mean_nees << " (dof 10), RMSE " << a.rmse_mm << " mm against the bound's "
            << a.bound_rmse_mm << " mm\n";
  EXPECT_EQ(a.sessions, 300);
  EXPECT_NEAR(a.mean_ratio_to_bound, 1.0, 0.14);
  EXPECT_NEAR(a.mean_nees, 10.0, 1.5);
}

// The classic method knows no latency. Its crossings are two-way, so their
// centres cancel it; its tip edges are one-way, each latched |v| tau later
// along the shank, away from the TCP: the tool comes out |v| tau = 0.3 mm
// longer along its axis (exactly so without noise). Each of 200 cells is
// run twice with the same draws, with and without the latency: the noise's
// own error (0.13 mm RMS) is common to both runs and leaves the difference
// only through second-order terms (the tool axis' error, ~1e-3 rad, times
// the shift), so its mean along the axis is |v| tau to 1%.
TEST(FixedBeamAccuracyTest, ClassicIsBiasedByTheLatencyAlongTheToolAxis) {
  std::mt19937_64 rng(16);
  constexpr int kTrials = 200;
  FixedBeamTrialOptions without = TrialOptions();
  without.latency_ms = 0.0;
  double shift_along = 0.0, shift_across = 0.0, sum_sq_without = 0.0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const Scenario cell = RandomFork(&rng);
    std::mt19937_64 draws(rng());
    std::mt19937_64 same_draws = draws;
    const StatusOr<TrialSession> late = FixedBeamSearch(cell, TrialOptions(), &draws);
    const StatusOr<TrialSession> on_time = FixedBeamSearch(cell, without, &same_draws);
    ASSERT_TRUE(late.ok() && on_time.ok());
    const StatusOr<CalibrationResult> a = EstimateFixedBeamClassic(late->session);
    const StatusOr<CalibrationResult> b = EstimateFixedBeamClassic(on_time->session);
    ASSERT_TRUE(a.ok()) << a.status().message();
    ASSERT_TRUE(b.ok()) << b.status().message();
    const Eigen::Vector3d axis = cell.tools[0].tcp_in_flange.normalized();
    const Eigen::Vector3d shift = a->tools[0].offset - b->tools[0].offset;
    shift_along += shift.dot(axis);
    shift_across += (shift - shift.dot(axis) * axis).norm();
    sum_sq_without += (b->tools[0].offset - cell.tools[0].tcp_in_flange).squaredNorm();
  }
  shift_along /= kTrials;
  shift_across /= kTrials;
  const FixedBeamTrialOptions o = TrialOptions();
  std::cout << "classic under " << o.latency_ms << " ms at " << o.speed_mm_s
            << " mm/s: mean tool shift along its axis " << shift_along << " mm, across "
            << shift_across << " mm; its tool RMSE without latency "
            << std::sqrt(sum_sq_without / kTrials) << " mm\n";
  const double expected = o.speed_mm_s * o.latency_ms * 1e-3;
  EXPECT_NEAR(shift_along, expected, 0.01 * expected);
}

}  // namespace
}  // namespace beamcal
