// Beam latency: an edge is latched lag = latency x scan speed further along
// its scan. Two-way scans cancel it in the located TCP, not in the raw
// edges; joint-edges estimates the lag where the edges determine it.
#include <gtest/gtest.h>

#include <cstdlib>

#include "bench/monte_carlo.h"
#include "bench/simulation.h"
#include "estimator/estimate.h"
#include "residuals/edge_error.h"

namespace beamcal {
namespace {

TEST(BeamEdgeLagErrorTest, AddsTheLagWithTheSignOfTheTransition) {
  const SensorAxes axes{1.0, -2.0, 3.0, 0.0};
  const double sigma = 0.01, lag = 0.004;
  const BeamEdgeError plain(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(), axes,
                            BeamLineAtDeg(45.0), 0.0, ScanAxis::kX, sigma);
  double q[4] = {0.0, 0.0, 0.0, 1.0}, p[3] = {0.0, 0.0, 0.0}, t[3] = {1.5, -2.2, 3.9};
  double radius = 0.5, r0 = 0.0;
  ASSERT_TRUE(plain(q, p, t, &radius, &r0));
  for (bool blocked : {true, false}) {
    const BeamEdgeLagError e(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(), axes,
                             BeamLineAtDeg(45.0), 0.0, ScanAxis::kX, blocked, sigma);
    double r = 0.0;
    ASSERT_TRUE(e(q, p, t, &radius, &lag, &r));
    // A late blocking edge lies inside the ball (residual -lag / sigma):
    // the model adds +lag / sigma; a clearing edge the opposite.
    EXPECT_NEAR(r - r0, (blocked ? 1.0 : -1.0) * lag / sigma, 1e-12) << blocked;
  }
  // A theta sweep's edge carries no lag term.
  const BeamEdgeLagError sweep(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(), axes,
                               BeamLineAtDeg(45.0), 0.0, ScanAxis::kTheta, true, sigma);
  double with = 0.0, without = 0.0, zero = 0.0;
  ASSERT_TRUE(sweep(q, p, t, &radius, &lag, &with));
  ASSERT_TRUE(sweep(q, p, t, &radius, &zero, &without));
  EXPECT_EQ(with, without);
}

Session LatencySession(uint64_t seed, bool two_way) {
  SimulationOptions o;
  o.seed = seed;
  o.cell.latency_s = 0.005;
  o.procedure.two_way = two_way;
  StatusOr<TrialSession> t = SimulateTrial(o);
  EXPECT_TRUE(t.ok()) << t.status().message();
  return t->session;
}

std::string Note(const CalibrationResult& r, const std::string& key) {
  for (const auto& [k, v] : r.notes)
    if (k == key) return v;
  return "";
}

TEST(EdgeLagTest, TwoWayScansWithLatencyEstimateTheLag) {
  // 5 ms at the cell's 2 mm/s scan speed: 0.01 mm, one sigma_edge, on every
  // edge. Issue 12: joint-edges refused 2 of 3 such sessions (the shifted
  // edges tripped the outlier test).
  const double expected_lag = 0.005 * SimulatedCellOptions().scan_speed_mm_s;
  for (uint64_t seed : {1, 2, 3}) {
    const Session s = LatencySession(seed, true);
    EstimateOptions options;
    options.method = Method::kJointEdges;
    const StatusOr<CalibrationResult> r = Estimate(s, options);
    ASSERT_TRUE(r.ok()) << seed << ": " << r.status().message();
    EXPECT_TRUE(r->residuals.outliers.empty()) << seed;
    const std::string note = Note(*r, "edge_lag");
    ASSERT_FALSE(note.empty()) << seed;
    double lag = 0.0, sigma = 0.0;
    ASSERT_EQ(std::sscanf(note.c_str(), "%lf mm +- %lf mm", &lag, &sigma), 2) << note;
    EXPECT_NEAR(lag, expected_lag, 5.0 * sigma) << note;
    // The tool within 5 of its sigmas of the truth.
    for (int i = 0; i < 3; ++i)
      EXPECT_NEAR(r->truth_error->tool_offset_mm[0].second(i), 0.0, 5.0 * *r->tools[0].sigma[i]);
  }
}

TEST(EdgeLagTest, OneWayScansDetermineItTooAndFindNoneWithoutLatency) {
  // One way, a lag shifts the x scans' edges along x and the y scans' along
  // y; with beams at 45 and 135 deg no TCP shift does both, so the lag is
  // still determined. Without latency it comes out zero.
  const double expected_lag = 0.005 * SimulatedCellOptions().scan_speed_mm_s;
  for (const double latency_s : {0.005, 0.0}) {
    SimulationOptions o;
    o.seed = 4;
    o.cell.latency_s = latency_s;
    const StatusOr<TrialSession> t = SimulateTrial(o);
    ASSERT_TRUE(t.ok()) << t.status().message();
    EstimateOptions options;
    options.method = Method::kJointEdges;
    const StatusOr<CalibrationResult> r = Estimate(t->session, options);
    ASSERT_TRUE(r.ok()) << r.status().message();
    double lag = 0.0, sigma = 0.0;
    ASSERT_EQ(std::sscanf(Note(*r, "edge_lag").c_str(), "%lf mm +- %lf mm", &lag, &sigma), 2);
    EXPECT_NEAR(lag, latency_s > 0.0 ? expected_lag : 0.0, 5.0 * sigma) << latency_s;
  }
}

}  // namespace
}  // namespace beamcal
