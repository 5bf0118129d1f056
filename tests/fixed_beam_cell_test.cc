// The simulated fixed-beam unit: latched poses by hand for a simple geometry,
// the noise it adds, and its search pattern.
#include "sim/fixed_beam_cell.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

namespace beamcal {
namespace {

// The sensor at the base; beam 0 along x through the origin, beam 1 through
// (5, 0, 0) along (1, 1, 0) / sqrt(2). A tool hanging straight down (flange z
// along -z of {B}): TCP 100 mm below the flange, radius 1.
Scenario SimpleCell(double beam_width = 0.0) {
  Scenario s;
  s.sensor.beams_deg.clear();
  s.sensor.has_travel = false;
  s.sensor.beam_width = beam_width;
  BeamLine x_axis, diagonal;
  diagonal.point = Eigen::Vector3d(5.0, 0.0, 0.0);
  diagonal.direction = Eigen::Vector3d(1.0, 1.0, 0.0).normalized();
  s.sensor.beams = {x_axis, diagonal};
  ToolTruth pin;
  pin.name = "pin";
  pin.radius = 1.0;
  pin.tcp_in_flange = Eigen::Vector3d(0.0, 0.0, 100.0);
  s.tools = {pin};
  return s;
}

Pose Down(const Eigen::Vector3d& flange_position) {
  return Pose(Eigen::Quaterniond(0.0, 1.0, 0.0, 0.0), flange_position);
}

std::unique_ptr<FixedBeamCell> MakeCell(const Scenario& s, const FixedBeamCellOptions& options,
                                        std::mt19937_64* rng) {
  StatusOr<std::unique_ptr<FixedBeamCell>> cell = FixedBeamCell::Create(s, options, rng);
  EXPECT_TRUE(cell.ok()) << cell.status().message();
  return std::move(*cell);
}

TEST(FixedBeamCellTest, ShankCrossingByHand) {
  std::mt19937_64 rng(1);
  FixedBeamCellOptions options;
  options.latency_ms = 2.0;
  std::unique_ptr<FixedBeamCell> cell = MakeCell(SimpleCell(), options, &rng);
  // The shank stands at x = 5 and moves in +y at 100 mm/s: beam 0 is blocked
  // for |y| <= 1, beam 1 (distance |y| / sqrt(2) in the plane) for |y| <=
  // sqrt(2). Latched 100 mm/s x 2 ms = 0.2 mm late.
  const StatusOr<std::vector<Edge>> edges =
      cell->Pass(Down({5.0, -10.0, 80.0}), Down({5.0, 10.0, 80.0}), 100.0);
  ASSERT_TRUE(edges.ok()) << edges.status().message();
  ASSERT_EQ(edges->size(), 4u);
  const struct {
    int beam;
    bool blocked;
    double y;
  } expected[] = {
      {1, true, -std::sqrt(2.0)}, {0, true, -1.0}, {0, false, 1.0}, {1, false, std::sqrt(2.0)}};
  for (int i = 0; i < 4; ++i) {
    const Edge& e = (*edges)[i];
    EXPECT_EQ(e.beam, expected[i].beam) << i;
    EXPECT_EQ(e.blocked, expected[i].blocked) << i;
    ASSERT_TRUE(e.base_from_flange && e.flange_velocity);
    EXPECT_LT(
        (e.base_from_flange->translation - Eigen::Vector3d(5.0, expected[i].y + 0.2, 80.0)).norm(),
        1e-9)
        << i;
    EXPECT_LT((*e.flange_velocity - Eigen::Vector3d(0.0, 100.0, 0.0)).norm(), 1e-12);
  }
  // The pass took its settle time and 20 mm at 100 mm/s.
  EXPECT_NEAR(cell->ElapsedSeconds(), FixedBeamCellOptions().settle_s + 0.2, 1e-12);
}

TEST(FixedBeamCellTest, BallAndBeamWidthByHand) {
  std::mt19937_64 rng(1);
  // Beam width 0.4: the tool reaches 1.2 mm. The TCP 0.6 mm above beam 0
  // (the shank further up): blocked while y^2 + 0.36 <= 1.44, |y| <= sqrt(1.08).
  std::unique_ptr<FixedBeamCell> cell = MakeCell(SimpleCell(0.4), FixedBeamCellOptions(), &rng);
  const StatusOr<std::vector<Edge>> edges =
      cell->Pass(Down({-20.0, 10.0, 100.6}), Down({-20.0, -10.0, 100.6}), 50.0);
  ASSERT_TRUE(edges.ok()) << edges.status().message();
  ASSERT_EQ(edges->size(), 2u);
  EXPECT_TRUE((*edges)[0].blocked);
  EXPECT_NEAR((*edges)[0].base_from_flange->translation.y(), std::sqrt(1.08), 1e-9);
  EXPECT_FALSE((*edges)[1].blocked);
  EXPECT_NEAR((*edges)[1].base_from_flange->translation.y(), -std::sqrt(1.08), 1e-9);
}

TEST(FixedBeamCellTest, TipSearchClearsWhenTheBallLeavesTheBeam) {
  std::mt19937_64 rng(1);
  FixedBeamCellOptions options;
  options.latency_ms = 2.0;
  std::unique_ptr<FixedBeamCell> cell = MakeCell(SimpleCell(), options, &rng);
  // Up along the tool axis at x = -20 (beam 0 only): the shank blocks beam 0
  // from the start; it clears when the TCP is 1 mm above it, flange z = 101,
  // latched 50 mm/s x 2 ms = 0.1 mm later.
  const StatusOr<std::vector<Edge>> edges =
      cell->Pass(Down({-20.0, 0.0, 95.0}), Down({-20.0, 0.0, 110.0}), 50.0);
  ASSERT_TRUE(edges.ok()) << edges.status().message();
  ASSERT_EQ(edges->size(), 1u);
  EXPECT_EQ((*edges)[0].beam, 0);
  EXPECT_FALSE((*edges)[0].blocked);
  EXPECT_NEAR((*edges)[0].base_from_flange->translation.z(), 101.1, 1e-9);
}

// The latches scatter along the path by speed x jitter and per axis by the
// path noise: over 4000 passes the sample sigma is within 5% (its own 1-sigma
// is sigma / sqrt(2 n) = 1.1%).
TEST(FixedBeamCellTest, JitterAndPathNoiseHaveTheirSigma) {
  std::mt19937_64 rng(7);
  FixedBeamCellOptions options;
  options.jitter_ms = 1.0;
  options.path_mm = 0.02;
  std::unique_ptr<FixedBeamCell> cell = MakeCell(SimpleCell(), options, &rng);
  constexpr int kPasses = 4000;
  double along = 0.0, across = 0.0;
  for (int i = 0; i < kPasses; ++i) {
    const StatusOr<std::vector<Edge>> edges =
        cell->Pass(Down({-20.0, -10.0, 80.0}), Down({-20.0, 10.0, 80.0}), 200.0);
    ASSERT_TRUE(edges.ok() && edges->size() == 2u);
    const Eigen::Vector3d off =
        (*edges)[0].base_from_flange->translation - Down({-20.0, -1.0, 80.0}).translation;
    along += off.y() * off.y();
    across += off.x() * off.x();
  }
  const double expected_along = std::hypot(200.0 * 1e-3, 0.02);
  EXPECT_NEAR(std::sqrt(along / kPasses), expected_along, 0.05 * expected_along);
  EXPECT_NEAR(std::sqrt(across / kPasses), 0.02, 0.05 * 0.02);
}

TEST(FixedBeamCellTest, RefusesPassesItCannotMake) {
  std::mt19937_64 rng(1);
  std::unique_ptr<FixedBeamCell> cell = MakeCell(SimpleCell(), FixedBeamCellOptions(), &rng);
  const Pose a = Down({0.0, -10.0, 80.0}), b = Down({0.0, 10.0, 80.0});
  EXPECT_EQ(cell->Pass(a, a, 100.0).status().code(), StatusCode::kInvalidInput);
  EXPECT_EQ(cell->Pass(a, b, 0.0).status().code(), StatusCode::kInvalidInput);
  const Pose turned(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ())) * a.rotation,
      b.translation);
  EXPECT_EQ(cell->Pass(a, turned, 100.0).status().code(), StatusCode::kInvalidInput);
  Scenario with_travel = SimpleCell();
  with_travel.sensor.has_travel = true;
  EXPECT_FALSE(FixedBeamCell::Create(with_travel, FixedBeamCellOptions(), &rng).ok());
}

// The fork's centre: beams crossing in projection, 6 mm apart in height.
TEST(FixedBeamCellTest, ForkCentreIsMidwayBetweenTheBeams) {
  ForkGeometry fork;
  fork.plane_gap_mm = 6.0;
  const Scenario s = ForkScenario(fork);
  EXPECT_LT((ForkCentre(s.sensor) - Eigen::Vector3d(0.0, 0.0, 3.0)).norm(), 1e-12);
}

// Every pass of the pattern on a fork: each crossing meets both beams, in
// and out, and every tip search ends with them clear.
TEST(FixedBeamCellTest, SearchPatternMeetsEveryBeam) {
  std::mt19937_64 rng(3);
  ForkGeometry fork;
  fork.angle_deg = 70.0;
  fork.plane_gap_mm = 4.0;
  std::unique_ptr<FixedBeamCell> cell =
      MakeCell(RandomForkScenario(fork, &rng), FixedBeamCellOptions(), &rng);
  const SearchPattern pattern;
  const StatusOr<Session> s = RunSearchPattern(pattern, cell.get());
  ASSERT_TRUE(s.ok()) << s.status().message();
  const size_t crossings =
      pattern.shanks_in_sensor.size() * pattern.depths_mm.size() * pattern.offsets_mm.size() * 2;
  ASSERT_EQ(s->observations.size(), crossings + pattern.shanks_in_sensor.size());
  for (const Observation& o : s->observations) {
    if (o.stage == "cross") {
      EXPECT_EQ(o.edges.size(), 4u) << o.id;
    } else {
      for (const Edge& e : o.edges) EXPECT_FALSE(e.blocked) << o.id;
      EXPECT_EQ(o.edges.size(), 2u) << o.id;
    }
  }
  EXPECT_GT(cell->ElapsedSeconds(), 0.0);
}

}  // namespace
}  // namespace beamcal
