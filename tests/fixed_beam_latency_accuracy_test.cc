// The latency target of fixed-beam units (issue 15): at 0-5 ms of signal
// latency and 50-250 mm/s, the joint estimate with the flange velocities and
// the latency estimated has a TCP error within 10% of the bound of the same
// sessions without latency (latency known to be zero).
//
// The target splits into three facts, each checked on its own:
// - A latency tau moves every latched position by v tau, and the model
//   estimates tau: the estimate at tau is the estimate at 0 with tau added
//   to the latency and nothing else changed. Run with the same draws
//   (common random numbers), the TCP estimates at 0 and at tau agree to the
//   solver's convergence, whatever the noise.
// - Estimating tau costs little precision: the bound with tau estimated is
//   within 10% (in RMS over the cells) of the bound with tau known. Both
//   bounds are computed, not sampled, so this needs no Monte Carlo margin.
// - The estimate reaches the bound with tau estimated (the Monte Carlo
//   below; the 1000-session gate of fixed_beam_accuracy_test at 3 ms too).
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <vector>

#include "bench/fixed_beam_trial.h"
#include "estimator/covariance.h"
#include "estimator/joint_estimator.h"
#include "tests/synthetic.h"

namespace beamcal {
namespace {

struct LatencyPoint {
  double squared_error_mm2 = 0.0;     // Sum of |dt|^2, latency estimated.
  double bound_zero_mm2 = 0.0;        // Sum of trace(CRLB_t), latency known 0.
  double bound_latency_mm2 = 0.0;     // Sum of trace(CRLB_t), latency estimated.
  double max_shift_from_zero_mm = 0;  // Largest |t(tau) - t(0)| over the cells.
  std::vector<double> ratios;         // |dt|^2 / trace(CRLB_t), latency estimated.
  int sessions = 0;
};

struct Cell {
  Scenario scenario;
  uint64_t draws = 0;
};

StatusOr<Session> SearchAt(const Cell& cell, double speed_mm_s, double latency_ms) {
  FixedBeamTrialOptions options;
  options.speed_mm_s = speed_mm_s;
  options.latency_ms = latency_ms;
  std::mt19937_64 rng(cell.draws);
  StatusOr<TrialSession> trial = FixedBeamSearch(cell.scenario, options, &rng);
  if (!trial.ok()) return trial.status();
  return trial->session;
}

StatusOr<Eigen::Vector3d> JointTcp(const Session& session) {
  JointEstimatorOptions joint;
  joint.estimate_latency = true;
  JointEstimate details;
  StatusOr<CalibrationResult> r = EstimateJoint(session, joint, &details);
  if (!r.ok()) return r.status();
  return details.parameters.tcp_in_flange[0];
}

double BoundTrace(const Session& session, const Cell& cell, double latency_ms, bool estimated) {
  CalibrationParameters truth = TruthParameters(cell.scenario);
  truth.latency_ms = latency_ms;
  ProblemOptions options = ProblemOptions::WithNoiseOf(session);
  options.estimate_latency = estimated;
  const StatusOr<CramerRaoBound> bound = ComputeCramerRaoBound(session, truth, options);
  EXPECT_TRUE(bound.ok()) << bound.status().message();
  return bound.ok() ? bound->ToolCovariance(cell.scenario.tools[0].name).trace() : NAN;
}

// `cells` random forks at one speed, each searched at every latency with
// the same draws (void: it asserts).
void AtSpeed(double speed_mm_s, const std::vector<double>& latencies_ms, int cells, uint64_t seed,
             std::vector<LatencyPoint>* points_out) {
  std::vector<LatencyPoint>& points = *points_out;
  points.assign(latencies_ms.size(), LatencyPoint());
  std::mt19937_64 rng(seed);
  for (int c = 0; c < cells; ++c) {
    FixedBeamTrialOptions options;
    options.speed_mm_s = speed_mm_s;
    Cell cell{RandomFixedBeamCell(options.SigmaEdgeMm(), &rng), 0};
    cell.draws = rng();
    const StatusOr<Session> zero = SearchAt(cell, speed_mm_s, 0.0);
    ASSERT_TRUE(zero.ok()) << zero.status().message();
    const StatusOr<Eigen::Vector3d> tcp_zero = JointTcp(*zero);
    ASSERT_TRUE(tcp_zero.ok()) << tcp_zero.status().message();
    const double bound_zero = BoundTrace(*zero, cell, 0.0, false);
    const Eigen::Vector3d& truth = cell.scenario.tools[0].tcp_in_flange;
    for (size_t i = 0; i < latencies_ms.size(); ++i) {
      const StatusOr<Session> late = SearchAt(cell, speed_mm_s, latencies_ms[i]);
      ASSERT_TRUE(late.ok()) << late.status().message();
      const StatusOr<Eigen::Vector3d> tcp = JointTcp(*late);
      EXPECT_TRUE(tcp.ok()) << speed_mm_s << " mm/s, " << latencies_ms[i]
                            << " ms: " << tcp.status().message();
      if (!tcp.ok()) continue;
      LatencyPoint& p = points[i];
      p.squared_error_mm2 += (*tcp - truth).squaredNorm();
      p.bound_zero_mm2 += bound_zero;
      const double bound_latency = BoundTrace(*late, cell, latencies_ms[i], true);
      p.bound_latency_mm2 += bound_latency;
      p.ratios.push_back((*tcp - truth).squaredNorm() / bound_latency);
      p.max_shift_from_zero_mm = std::max(p.max_shift_from_zero_mm, (*tcp - *tcp_zero).norm());
      ++p.sessions;
    }
  }
}

// The bench's noise: each latch N(0, 0.1 ms) late, so N(0, 0.1 ms x speed)
// along the path, declared as sigma_edge (0.005-0.025 mm).
TEST(FixedBeamLatencyAccuracyTest, TcpErrorWithinTenPercentOfTheZeroLatencyBound) {
  const std::vector<double> speeds_mm_s = {50.0, 150.0, 250.0};
  const std::vector<double> latencies_ms = {0.0, 1.0, 3.0, 5.0};
  constexpr int kCells = 200;
  // One column's ratios: the other latencies repeat the same draws.
  std::vector<double> ratios;
  for (double speed : speeds_mm_s) {
    std::vector<LatencyPoint> points;
    AtSpeed(speed, latencies_ms, kCells, 15 + static_cast<uint64_t>(speed), &points);
    if (HasFatalFailure()) return;
    for (size_t i = 0; i < points.size(); ++i) {
      const LatencyPoint& p = points[i];
      ASSERT_EQ(p.sessions, kCells) << speed << " mm/s, " << latencies_ms[i] << " ms";
      const double rms_error = std::sqrt(p.squared_error_mm2 / p.sessions);
      const double rms_zero = std::sqrt(p.bound_zero_mm2 / p.sessions);
      const double rms_latency = std::sqrt(p.bound_latency_mm2 / p.sessions);
      std::cout << speed << " mm/s, " << latencies_ms[i] << " ms: TCP RMS error " << rms_error
                << " mm, zero-latency bound " << rms_zero << " mm (ratio " << rms_error / rms_zero
                << "), bound with the latency estimated " << rms_latency << " mm (ratio "
                << rms_latency / rms_zero << "), largest shift from the estimate at 0 ms "
                << p.max_shift_from_zero_mm << " mm\n";
      // The joint solve stops when a step changes the cost by less than
      // 1e-12 of it (which leaves an estimate about sqrt(1e-12) sigma, 1e-8
      // mm, from its minimum) or the parameters by less than 1e-12 of them
      // (3e-10 mm on a 300 mm tool): 1e-6 mm is far above both and far
      // below the noise's 0.005 mm.
      EXPECT_LT(p.max_shift_from_zero_mm, 1e-6) << speed << " mm/s, " << latencies_ms[i] << " ms";
      EXPECT_LT(rms_latency, 1.10 * rms_zero) << speed << " mm/s, " << latencies_ms[i] << " ms";
      if (i == 0) ratios.insert(ratios.end(), p.ratios.begin(), p.ratios.end());
    }
  }
  // The 2400 estimates share 600 noise draws (the latencies repeat each
  // cell's), so the Monte Carlo has 600 independent sessions. Their ratios
  // are chi-squares of 1-3 dof over their mean (1 where one direction of
  // the tool dominates the bound), so the mean's standard error is taken
  // from their own spread (sqrt(2 / 600) = 5.8% for 1 dof, 3.3% for 3): the
  // mean must lie within 3 of them of 1.
  double mean = 0.0, spread = 0.0;
  for (double r : ratios) mean += r / ratios.size();
  for (double r : ratios) spread += (r - mean) * (r - mean) / (ratios.size() - 1);
  const double standard_error = std::sqrt(spread / ratios.size());
  std::cout << "mean |dt|^2/CRLB with the latency estimated over " << ratios.size()
            << " sessions: " << mean << " (standard error " << standard_error << ")\n";
  EXPECT_NEAR(mean, 1.0, 3.0 * standard_error);
}

}  // namespace
}  // namespace beamcal
