// Fixed-beam sensors (FORMAT.md, "Fixed-beam sensors"): general beam lines,
// a sensor without axes, edges at latched flange poses with velocities, the
// latency known or estimated.
#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <random>
#include <tuple>

#include "core/session_io.h"
#include "core/text.h"
#include "estimator/estimate.h"
#include "estimator/fixed_beam_classic.h"
#include "residuals/edge_error.h"
#include "residuals/latched_edge_error.h"
#include "sim/fixed_beam_cell.h"

namespace beamcal {
namespace {

constexpr double kExactMm = 1e-6;
constexpr double kSigma = 0.01;

// The latched edge's residual (one block, latency `latency_ms`) at the
// identity sensor pose.
double Residual(const Pose& flange, const Eigen::Vector3d& velocity, const BeamLine& beam,
                const Eigen::Vector3d& tcp_in_flange, double radius, double latency_ms) {
  std::unique_ptr<ceres::CostFunction> cost(
      LatchedEdgeError::Create(flange, velocity, SensorAxes{}, beam, 0.0, kSigma));
  const double q[4] = {0.0, 0.0, 0.0, 1.0}, p[3] = {0.0, 0.0, 0.0};
  const double* parameters[] = {q, p, tcp_in_flange.data(), &radius, &latency_ms};
  double r = 0.0;
  EXPECT_TRUE(cost->Evaluate(parameters, &r, nullptr));
  return r;
}

// A tool hanging straight down from a flange at `flange_position`
// (flange z along -z of {B}): TCP 100 mm below it.
Pose DownFlange(const Eigen::Vector3d& flange_position) {
  return Pose(Eigen::Quaterniond(0.0, 1.0, 0.0, 0.0), flange_position);
}

TEST(LatchedEdgeErrorTest, ShankAndBallByHand) {
  const Eigen::Vector3d t(0.0, 0.0, 100.0);  // Flange z is down: TCP 100 mm below.
  const BeamLine beam_x;                     // The x axis.
  // The beam 40 mm above the TCP crosses the shank, 0.7 mm beside it in y:
  // the distance is 0.7, with radius 0.5 0.2 mm too far.
  const Pose shank = DownFlange({5.0, 0.7, 60.0});
  EXPECT_NEAR(Residual(shank, Eigen::Vector3d::Zero(), beam_x, t, 0.5, 0.0), 0.2 / kSigma, 1e-9);
  // Along y the distance grows as the path: gain 1; at 45 deg to the beam's
  // normal, gain 1 / sqrt(2) (the residual is the shift along the path).
  EXPECT_NEAR(Residual(shank, {0.0, 100.0, 0.0}, beam_x, t, 0.5, 0.0), 0.2 / kSigma, 1e-9);
  EXPECT_NEAR(Residual(shank, {0.0, 100.0, 100.0}, beam_x, t, 0.5, 0.0),
              0.2 * std::sqrt(2.0) / kSigma, 1e-9);
  // The beam 3 mm below the TCP sees the ball only: distance 3.
  const Pose ball = DownFlange({5.0, 0.0, 103.0});
  EXPECT_NEAR(Residual(ball, Eigen::Vector3d::Zero(), beam_x, t, 0.5, 0.0), 2.5 / kSigma, 1e-9);
  // Diagonally below and beside: the ball's centre at (0, 3, 4) from the line.
  const Pose corner = DownFlange({5.0, 3.0, 104.0});
  EXPECT_NEAR(Residual(corner, Eigen::Vector3d::Zero(), beam_x, t, 0.5, 0.0), 4.5 / kSigma, 1e-9);
  // A beam line off the origin: through (0, 0.2, 40) it touches the shank.
  BeamLine offset;
  offset.point = Eigen::Vector3d(0.0, 0.2, 40.0);
  EXPECT_NEAR(Residual(shank, Eigen::Vector3d::Zero(), offset, t, 0.5, 0.0), 0.0, 1e-9);
}

// The tool's axis on the beam line: the residual is -(r + w/2) / (sigma g)
// with a finite Jacobian (the norm's derivative at 0 would be NaN).
TEST(LatchedEdgeErrorTest, FiniteWhereTheAxisMeetsTheLine) {
  const Eigen::Vector3d t(0.0, 0.0, 100.0);
  std::unique_ptr<ceres::CostFunction> cost(
      LatchedEdgeError::Create(DownFlange({5.0, 0.0, 60.0}), Eigen::Vector3d(0.0, 100.0, 0.0),
                               SensorAxes{}, BeamLine(), 0.0, kSigma));
  const double q[4] = {0.0, 0.0, 0.0, 1.0}, p[3] = {0.0, 0.0, 0.0}, radius = 0.5, latency = 0.0;
  const double* parameters[] = {q, p, t.data(), &radius, &latency};
  double r = 0.0;
  double jq[4], jp[3], jt[3], jr[1], jl[1];
  double* jacobians[] = {jq, jp, jt, jr, jl};
  ASSERT_TRUE(cost->Evaluate(parameters, &r, jacobians));
  // The gain is 0 on the line: bounded by kMinPathGain.
  EXPECT_NEAR(r, -0.5 / kSigma / LatchedEdgeError::kMinPathGain, 1e-9);
  EXPECT_TRUE(std::isfinite(jr[0]) && std::isfinite(jl[0]));
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(std::isfinite(jq[i]));
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(std::isfinite(jp[i]) && std::isfinite(jt[i]));
}

TEST(LatchedEdgeErrorTest, LatencyMovesTheLatchedPoseBackAlongThePath) {
  const Eigen::Vector3d t(0.0, 0.0, 100.0);
  const BeamLine beam_x;
  // Latched 0.5 + 0.3 mm from the line at 150 mm/s in +y: 2 ms of latency put
  // the true position 0.3 mm back, on the ball's radius.
  const Pose latched = DownFlange({0.0, 0.8, 60.0});
  const Eigen::Vector3d velocity(0.0, 150.0, 0.0);
  EXPECT_NEAR(Residual(latched, velocity, beam_x, t, 0.5, 0.0), 0.3 / kSigma, 1e-9);
  EXPECT_NEAR(Residual(latched, velocity, beam_x, t, 0.5, 2.0), 0.0, 1e-9);
}

// sensor.beams serve the actuated sensor's edges too: a line off R's origin,
// out of its xy-plane, in BeamEdgeError (the ball alone, at axes q).
TEST(BeamEdgeErrorTest, GeneralBeamLineByHand) {
  BeamLine beam;
  beam.point = Eigen::Vector3d(0.0, 0.3, 2.0);
  beam.direction = Eigen::Vector3d(1.0, 0.0, 1.0).normalized();
  // TCP in {S} = t (identity poses); in {R} at axes (1, 0, 0, 0) it is t - (1, 0, 0).
  // Its offset from the line: (2, 0.3 + 0.8, 2) - beam.point = (2, 0.8, 0),
  // of which 0.8 in y is across the line and (2, 0, 0) has sqrt(2) along it
  // and sqrt(2) across: distance sqrt(0.64 + 2).
  const Eigen::Vector3d t(3.0, 1.1, 2.0);
  const BeamEdgeError e(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(),
                        SensorAxes{1.0, 0.0, 0.0, 0.0}, beam, 0.0, ScanAxis::kUnknown, kSigma);
  const double q[4] = {0.0, 0.0, 0.0, 1.0}, p[3] = {0.0, 0.0, 0.0}, radius = 0.5;
  double r = 0.0;
  ASSERT_TRUE(e(q, p, t.data(), &radius, &r));
  EXPECT_NEAR(r, (std::sqrt(0.64 + 2.0) - 0.5) / kSigma, 1e-9);
}

// A fixed fork of two beams, the second 6 mm above the first and at 80 deg
// to it, out of its plane; noise-free sessions of the simulated unit
// (sim/fixed_beam_cell.h), which finds each edge from the geometry.
struct Fork {
  Pose base_from_sensor =
      Pose(Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d(0.1, -0.2, 1.0).normalized())),
           Eigen::Vector3d(850.0, -120.0, 310.0));
  Eigen::Vector3d tcp_in_flange{2.5, -1.5, 160.0};
  double radius = 1.5;
  double latency_ms = 3.0;
  std::vector<BeamLine> beams;

  Fork() {
    BeamLine a, b;
    a.direction = Eigen::Vector3d(std::cos(0.3), std::sin(0.3), 0.0);
    b.point = Eigen::Vector3d(1.0, -2.0, 6.0);
    b.direction = Eigen::Vector3d(std::cos(1.7), std::sin(1.7), 0.02).normalized();
    beams = {a, b};
  }

  Scenario MakeScenario() const {
    Scenario scenario;
    scenario.sensor.beams_deg.clear();
    scenario.sensor.beams = beams;
    scenario.sensor.has_travel = false;
    scenario.sensor.sigma_edge = kSigma;
    scenario.base_from_sensor = base_from_sensor;
    ToolTruth pin;
    pin.name = "pin";
    pin.radius = radius;
    pin.tcp_in_flange = tcp_in_flange;
    scenario.tools = {pin};
    return scenario;
  }

  // The search pattern: across both beams at two heights above the tip, in
  // both directions and at two speeds, in four tool orientations; and along
  // the tool axis up through the crossing until the beams clear.
  // With one_way, every pass across the beams in +x at 100 mm/s and no tip
  // search: a latency then shifts every edge alike, as the sensor position.
  Session MakeSession(bool one_way = false) const {
    FixedBeamCellOptions options;
    options.latency_ms = latency_ms;
    std::mt19937_64 rng(1);
    StatusOr<std::unique_ptr<FixedBeamCell>> cell =
        FixedBeamCell::Create(MakeScenario(), options, &rng);
    EXPECT_TRUE(cell.ok()) << cell.status().message();
    SearchPattern pattern;
    pattern.speeds_mm_s = one_way ? std::vector<double>{100.0} : std::vector<double>{50.0, 200.0};
    pattern.two_way = !one_way;
    pattern.tip_travel_mm = one_way ? 0.0 : 15.0;
    StatusOr<Session> session = RunSearchPattern(pattern, cell->get());
    EXPECT_TRUE(session.ok()) << session.status().message();
    return *session;
  }
};

EstimateOptions FromNearTruth(const Fork& fork, const Session& session) {
  EstimateOptions options;
  options.method = Method::kJoint;
  options.joint.initialization = Initialization::kGiven;
  CalibrationParameters start = CalibrationParameters::FromSession(session);
  start.base_from_sensor =
      Pose(fork.base_from_sensor.rotation *
               Eigen::Quaterniond(Eigen::AngleAxisd(0.01, Eigen::Vector3d(1, 2, 3).normalized())),
           fork.base_from_sensor.translation + Eigen::Vector3d(0.4, -0.3, 0.5));
  start.tcp_in_flange[0] = fork.tcp_in_flange + Eigen::Vector3d(-0.5, 0.3, 0.4);
  start.latency_ms = 0.0;
  options.joint.initial = start;
  return options;
}

void ExpectExact(const CalibrationResult& r) {
  ASSERT_TRUE(r.truth_error.has_value());
  EXPECT_LT(r.truth_error->tool_offset_mm[0].second.norm(), kExactMm);
  EXPECT_LT(r.truth_error->sensor_p_mm, kExactMm);
  EXPECT_LT(r.truth_error->sensor_rot_deg, 1e-6);
  EXPECT_EQ(r.unobservable.size(), 0u);
}

TEST(FixedBeamTest, KnownLatencyIsCorrectedExactly) {
  const Fork fork;
  Session s = fork.MakeSession();
  s.sensor.latency_ms = fork.latency_ms;
  const StatusOr<CalibrationResult> r = Estimate(s, FromNearTruth(fork, s));
  ASSERT_TRUE(r.ok()) << r.status().message();
  ExpectExact(*r);
  EXPECT_FALSE(r->sensor_latency_ms.has_value());
}

TEST(FixedBeamTest, EstimatedLatencyIsRecoveredExactly) {
  const Fork fork;
  const Session s = fork.MakeSession();
  EstimateOptions options = FromNearTruth(fork, s);
  options.joint.estimate_latency = true;
  const StatusOr<CalibrationResult> r = Estimate(s, options);
  ASSERT_TRUE(r.ok()) << r.status().message();
  ExpectExact(*r);
  ASSERT_TRUE(r->sensor_latency_ms.has_value());
  EXPECT_NEAR(*r->sensor_latency_ms, fork.latency_ms, 1e-6);
  ASSERT_TRUE(r->sensor_latency_sigma_ms.has_value());
  EXPECT_GT(*r->sensor_latency_sigma_ms, 0.0);
  ASSERT_EQ(r->covariance_labels.back(), "latency_ms");
}

// Without the latency the latched poses are 0.15-0.6 mm late along each path:
// the fit no longer matches the declared 0.01 mm (refused, exit 4), which is
// what makes an unmodelled latency visible.
TEST(FixedBeamTest, AnIgnoredLatencyDoesNotFit) {
  const Fork fork;
  const Session s = fork.MakeSession();
  const StatusOr<CalibrationResult> r = Estimate(s, FromNearTruth(fork, s));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotConverged) << r.status().message();
  // The refusal names the cause and the latency that fits (noise-free: the
  // session's own, to the three digits printed).
  const std::string& m = r.status().message();
  EXPECT_NE(m.find("the latched edges come late: with a signal latency of " +
                   FormatNumber("%.3g", fork.latency_ms) + " ms they fit"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("--estimate-latency"), std::string::npos) << m;
}

TEST(FixedBeamTest, ALatencyOfOneWayPassesAtOneSpeedIsUndetermined) {
  const Fork fork;
  const Session s = fork.MakeSession(/*one_way=*/true);
  EstimateOptions options = FromNearTruth(fork, s);
  options.joint.estimate_latency = true;
  const StatusOr<CalibrationResult> r = Estimate(s, options);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnobservable);
  EXPECT_NE(r.status().message().find("the latency is undetermined"), std::string::npos)
      << r.status().message();
}

TEST(FixedBeamTest, EstimatingTheLatencyNeedsVelocities) {
  const Fork fork;
  Session s = fork.MakeSession();
  for (Observation& o : s.observations)
    for (Edge& e : o.edges) e.flange_velocity.reset();
  EstimateOptions options = FromNearTruth(fork, s);
  options.joint.estimate_latency = true;
  const StatusOr<CalibrationResult> r = Estimate(s, options);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
  EXPECT_NE(r.status().message().find("flange_velocity"), std::string::npos);
}

// A velocity of zero carries no latency: estimating it from such edges alone
// is refused as if they had none.
TEST(FixedBeamTest, EstimatingTheLatencyNeedsAVelocityOtherThanZero) {
  const Fork fork;
  Session s = fork.MakeSession();
  for (Observation& o : s.observations)
    for (Edge& e : o.edges) e.flange_velocity = Eigen::Vector3d::Zero();
  EstimateOptions options = FromNearTruth(fork, s);
  options.joint.estimate_latency = true;
  const StatusOr<CalibrationResult> r = Estimate(s, options);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
  EXPECT_NE(r.status().message().find("flange_velocity other than zero"), std::string::npos)
      << r.status().message();
}

// The classic method and the joint estimate from it, on noise-free sessions
// of the simulated unit: no start given.
Session SimulatedFork(const Scenario& scenario, double latency_ms, const SearchPattern& pattern) {
  FixedBeamCellOptions options;
  options.latency_ms = latency_ms;
  std::mt19937_64 rng(1);
  StatusOr<std::unique_ptr<FixedBeamCell>> cell = FixedBeamCell::Create(scenario, options, &rng);
  EXPECT_TRUE(cell.ok()) << cell.status().message();
  StatusOr<Session> session = RunSearchPattern(pattern, cell->get());
  EXPECT_TRUE(session.ok()) << session.status().message();
  return *session;
}

void ExpectExactWithoutObservability(const CalibrationResult& r) {
  ASSERT_TRUE(r.truth_error.has_value());
  EXPECT_LT(r.truth_error->tool_offset_mm[0].second.norm(), kExactMm);
  EXPECT_LT(r.truth_error->sensor_p_mm, kExactMm);
  EXPECT_LT(r.truth_error->sensor_rot_deg, 1e-6);
}

EstimateOptions WithMethod(Method method) {
  EstimateOptions options;
  options.method = method;
  return options;
}

// Forks of 2-4 beams, at right and other angles, in one plane and in
// several; random sensors and tools.
std::vector<Scenario> ForkCells() {
  std::vector<Scenario> cells;
  const Fork fork;
  cells.push_back(fork.MakeScenario());
  const struct {
    int beams;
    double angle_deg, gap_mm;
  } forks[] = {{2, 90.0, 0.0}, {2, 60.0, 5.0}, {3, 55.0, 0.0}, {4, 40.0, 3.0}};
  std::mt19937_64 rng(11);
  for (const auto& f : forks) {
    ForkGeometry geometry;
    geometry.beams = f.beams;
    geometry.angle_deg = f.angle_deg;
    geometry.plane_gap_mm = f.gap_mm;
    geometry.sigma_edge = kSigma;
    Scenario s = RandomForkScenario(geometry, &rng);
    cells.push_back(s);
  }
  return cells;
}

TEST(FixedBeamClassicTest, RecoversNoiseFreeForksExactly) {
  for (const Scenario& cell : ForkCells()) {
    SCOPED_TRACE(cell.name + " with " + std::to_string(cell.sensor.NumBeams()) + " beams");
    const Session s = SimulatedFork(cell, 0.0, SearchPattern());
    const StatusOr<CalibrationResult> r = Estimate(s, WithMethod(Method::kClassic));
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_EQ(r->method, "classic");
    ExpectExactWithoutObservability(*r);
  }
}

TEST(FixedBeamClassicTest, JointStartsFromItAndRecoversTheLatency) {
  for (const Scenario& cell : ForkCells()) {
    SCOPED_TRACE(cell.name + " with " + std::to_string(cell.sensor.NumBeams()) + " beams");
    const Session s = SimulatedFork(cell, 3.0, SearchPattern());
    EstimateOptions options = WithMethod(Method::kJoint);
    options.joint.estimate_latency = true;
    const StatusOr<CalibrationResult> r = Estimate(s, options);
    ASSERT_TRUE(r.ok()) << r.status().message();
    ExpectExact(*r);
    ASSERT_TRUE(r->sensor_latency_ms.has_value());
    EXPECT_NEAR(*r->sensor_latency_ms, 3.0, 1e-6);
  }
}

// A right-angled planar fork fits a half-turned sensor alike: the joint
// result says its start took the classic method's convention.
TEST(FixedBeamClassicTest, TheJointResultNamesTheConventionOfASymmetricFork) {
  const Session s = SimulatedFork(ForkScenario(ForkGeometry()), 0.0, SearchPattern());
  const StatusOr<CalibrationResult> r = Estimate(s, WithMethod(Method::kJoint));
  ASSERT_TRUE(r.ok()) << r.status().message();
  ExpectExact(*r);
  std::string initialization;
  for (const auto& [key, note] : r->notes)
    if (key == "initialization") initialization = note;
  EXPECT_NE(initialization.find("half-turned sensor"), std::string::npos) << initialization;
}

// A known latency is corrected before the crossings are paired: exact again.
TEST(FixedBeamClassicTest, CorrectsAKnownLatency) {
  const Fork fork;
  Session s = SimulatedFork(fork.MakeScenario(), fork.latency_ms, SearchPattern());
  s.sensor.latency_ms = fork.latency_ms;
  const StatusOr<CalibrationResult> r = Estimate(s, WithMethod(Method::kClassic));
  ASSERT_TRUE(r.ok()) << r.status().message();
  ExpectExactWithoutObservability(*r);
}

// The pairs come from the edges' states and positions along the path, not
// from the order they are written in.
TEST(FixedBeamClassicTest, PairsEdgesWrittenInAnyOrder) {
  const Fork fork;
  Session s = SimulatedFork(fork.MakeScenario(), 0.0, SearchPattern());
  const FixedBeamEdges before = PairLatchedEdges(s, FixedBeamClassicOptions());
  std::mt19937_64 rng(5);
  for (Observation& o : s.observations) std::shuffle(o.edges.begin(), o.edges.end(), rng);
  const FixedBeamEdges after = PairLatchedEdges(s, FixedBeamClassicOptions());
  EXPECT_EQ(after.crossings.size(), before.crossings.size());
  EXPECT_EQ(after.unpaired.size(), before.unpaired.size());
  const StatusOr<CalibrationResult> r = Estimate(s, WithMethod(Method::kClassic));
  ASSERT_TRUE(r.ok()) << r.status().message();
  ExpectExactWithoutObservability(*r);
}

// By hand: a pass blocked at flange x = 1 and cleared at x = 3 (latched 0.2
// mm late at 100 mm/s with 2 ms known) crosses at x = 2; a clear edge of
// another beam with no entry is unpaired.
TEST(FixedBeamClassicTest, CrossingCentreByHand) {
  Session s;
  s.sensor.beams_deg.clear();
  s.sensor.beams = {BeamLine(), BeamLine()};
  s.sensor.has_travel = false;
  s.sensor.latency_ms = 2.0;
  s.tools.push_back(Tool{"pin", 1.0, std::nullopt});
  Observation o;
  o.id = "p0";
  o.tool = "pin";
  o.has_flange = false;
  for (const auto& [beam, blocked, x] :
       {std::tuple<int, bool, double>{0, false, 3.2}, {1, false, 0.5}, {0, true, 1.2}}) {
    Edge e;
    e.beam = beam;
    e.blocked = blocked;
    e.base_from_flange = Pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(x, 0.0, 0.0));
    e.flange_velocity = Eigen::Vector3d(100.0, 0.0, 0.0);
    o.edges.push_back(e);
  }
  s.observations.push_back(o);
  const FixedBeamEdges edges = PairLatchedEdges(s, FixedBeamClassicOptions());
  ASSERT_EQ(edges.crossings.size(), 1u);
  EXPECT_EQ(edges.crossings[0].beam, 0);
  EXPECT_NEAR(edges.crossings[0].centre.x(), 2.0, 1e-12);
  ASSERT_EQ(edges.unpaired.size(), 1u);
  EXPECT_EQ(edges.unpaired[0].beam, 1);
  EXPECT_NEAR(edges.unpaired[0].base_from_flange.translation.x(), 0.3, 1e-12);
}

// What the crossings cannot determine is exit 3, named.
TEST(FixedBeamClassicTest, NamesWhatTheCrossingsLeaveUndetermined) {
  const Fork fork;
  SearchPattern one_orientation;
  one_orientation.shanks_in_sensor = {{0.0, 0.0, 1.0}};
  one_orientation.spins_deg = {0.0};
  SearchPattern no_tip;
  no_tip.tip_travel_mm = 0.0;
  const struct {
    SearchPattern pattern;
    const char* words;
  } cases[] = {{one_orientation, "two or more flange orientations"},
               {no_tip, "its length along the axis is undetermined"}};
  for (const auto& c : cases) {
    const Session s = SimulatedFork(fork.MakeScenario(), 0.0, c.pattern);
    for (Method method : {Method::kClassic, Method::kJoint}) {
      const StatusOr<CalibrationResult> r = Estimate(s, WithMethod(method));
      ASSERT_FALSE(r.ok());
      EXPECT_EQ(r.status().code(), StatusCode::kUnobservable);
      EXPECT_NE(r.status().message().find(c.words), std::string::npos) << r.status().message();
    }
  }
  // One beam alone: no sensor frame.
  Scenario single = fork.MakeScenario();
  single.sensor.beams.resize(1);
  const Session s = SimulatedFork(single, 0.0, SearchPattern());
  const StatusOr<CalibrationResult> r = Estimate(s, WithMethod(Method::kClassic));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnobservable);
  EXPECT_NE(r.status().message().find("two beams that are not parallel"), std::string::npos)
      << r.status().message();
}

// Two places per orientation (one depth, two offsets) leave the classic
// method without a plane per beam, so it cannot start the joint estimate;
// a session that carries its nominal cell (as `beamcal run` logs it, here
// the truth 0.5 mm per axis and 0.5 deg off: a drawing's offset rounded to
// whole mm is within 0.5 mm per axis) starts from that instead and
// recovers the truth exactly, and says so. Without the nominal cell: exit
// 3 as before. (From 1 mm per axis off, one of these forks, two beams with
// crossings at one depth, ends in a wrong minimum, which the fit check
// refuses.)
TEST(FixedBeamClassicTest, JointStartsFromTheNominalCellWhereTheClassicMethodCannot) {
  for (const Scenario& cell : ForkCells()) {
    SCOPED_TRACE(cell.name + " with " + std::to_string(cell.sensor.NumBeams()) + " beams");
    SearchPattern one_depth;
    one_depth.depths_mm = {8.0};
    Session s = SimulatedFork(cell, 0.0, one_depth);
    ASSERT_EQ(Estimate(s, WithMethod(Method::kClassic)).status().code(), StatusCode::kUnobservable);
    EXPECT_EQ(Estimate(s, WithMethod(Method::kJoint)).status().code(), StatusCode::kUnobservable);
    s.nominal = Nominal();
    const Eigen::Vector3d off(0.5, -0.5, 0.5);
    s.nominal->base_from_sensor =
        Pose(cell.base_from_sensor.rotation *
                 Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * kDegToRad, off.normalized())),
             cell.base_from_sensor.translation + off);
    s.nominal->tcp_in_flange = {{cell.tools[0].name, cell.tools[0].tcp_in_flange + off}};
    const StatusOr<CalibrationResult> r = Estimate(s, WithMethod(Method::kJoint));
    ASSERT_TRUE(r.ok()) << r.status().message();
    ExpectExact(*r);
    bool noted = false;
    for (const auto& [key, note] : r->notes)
      noted = noted || (key == "initialization" && note.rfind("nominal", 0) == 0);
    EXPECT_TRUE(noted);
  }
}

// beams replaces beams_deg: a session that sets beams and keeps the default
// beams_deg is written with beams alone, which the reader takes back.
TEST(FixedBeamTest, BeamsAloneAreWrittenInPlaceOfTheDefaultBeamsDeg) {
  const Fork fork;
  Session s = fork.MakeSession();
  s.sensor.beams_deg = SensorSpec().beams_deg;
  ASSERT_FALSE(s.sensor.beams_deg.empty());
  const StatusOr<std::string> text = SessionToJson(s);
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(text->find("beams_deg"), std::string::npos);
  const StatusOr<Session> back = ParseSession(*text, "fork.json");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->sensor.beams.size(), 2u);
}

TEST(FixedBeamTest, SessionRoundTripsThroughItsFile) {
  const Fork fork;
  Session s = fork.MakeSession();
  s.sensor.latency_ms = 2.5;
  const StatusOr<std::string> text = SessionToJson(s);
  ASSERT_TRUE(text.ok());
  const StatusOr<Session> back = ParseSession(*text, "fork.json");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_FALSE(back->sensor.has_travel);
  EXPECT_EQ(back->sensor.latency_ms, 2.5);
  ASSERT_EQ(back->sensor.beams.size(), 2u);
  EXPECT_LT((back->sensor.beams[1].direction - fork.beams[1].direction).norm(), 1e-12);
  EXPECT_LT((back->sensor.beams[1].point - fork.beams[1].point).norm(), 1e-12);
  ASSERT_EQ(back->observations.size(), s.observations.size());
  for (size_t i = 0; i < s.observations.size(); ++i) {
    const Observation& a = s.observations[i];
    const Observation& b = back->observations[i];
    EXPECT_FALSE(b.has_flange);
    ASSERT_EQ(a.edges.size(), b.edges.size());
    for (size_t e = 0; e < a.edges.size(); ++e) {
      ASSERT_TRUE(b.edges[e].base_from_flange && b.edges[e].flange_velocity);
      EXPECT_LT(
          (b.edges[e].base_from_flange->translation - a.edges[e].base_from_flange->translation)
              .norm(),
          1e-9);
      EXPECT_LT((*b.edges[e].flange_velocity - *a.edges[e].flange_velocity).norm(), 1e-9);
      EXPECT_EQ(b.edges[e].axes.Position(), Eigen::Vector3d::Zero());
    }
    EXPECT_EQ(b.base_from_flange.translation, b.edges.front().base_from_flange->translation);
  }
  // The written text holds neither travel nor axes.
  EXPECT_EQ(text->find("travel"), std::string::npos);
  EXPECT_EQ(text->find("axes"), std::string::npos);
}

// A fixed-beam session with one mistake each: the reader names the file, the
// observation and the field.
std::string SessionWith(const std::string& sensor, const std::string& observation) {
  return R"({"format": "beamcal-session", "version": 1, "sensor": )" + sensor +
         R"(, "tools": {"pin": {"radius": 1.5}}, "observations": [)" + observation + "]}";
}

constexpr char kSensor[] =
    R"({"beams": [{"point": [0, 0, 0], "dir": [1, 0, 0]}, {"point": [0, 0, 5], "dir": [0, 1, 0]}],
        "sigma_edge": 0.01})";
constexpr char kPose[] = R"({"p": [800, 0, 400], "q_wxyz": [0, 1, 0, 0]})";

std::string Edge(const std::string& extra) {
  return R"({"beam": 0, "blocked": true, "flange": )" + std::string(kPose) + extra + "}";
}

TEST(FixedBeamReaderTest, ReadsAValidSession) {
  const StatusOr<Session> s =
      ParseSession(SessionWith(kSensor, R"({"id": "p0", "edges": [)" +
                                            Edge(R"(, "flange_velocity": [0, 100, 0])") + "]}"),
                   "ok.json");
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_FALSE(s->sensor.has_travel);
  EXPECT_EQ(s->sensor.NumBeams(), 2);
  EXPECT_FALSE(s->observations[0].has_flange);
  EXPECT_EQ(*s->observations[0].edges[0].flange_velocity, Eigen::Vector3d(0, 100, 0));
}

TEST(FixedBeamReaderTest, RefusesMistakesNamingTheField) {
  const struct {
    std::string text;
    std::string field;
  } cases[] = {
      {SessionWith(R"({"beams": [{"point": [0, 0, 0], "dir": [0, 0, 0]}]})",
                   R"({"id": "p0", "edges": [)" + Edge("") + "]}"),
       "sensor.beams[0].dir"},
      {SessionWith(R"({"beams": [{"point": [0, 0, 0], "dir": [1, 0, 0]}], "beams_deg": [0]})",
                   R"({"id": "p0", "edges": [)" + Edge("") + "]}"),
       "sensor.beams"},
      {SessionWith(R"({"beams": [{"point": [0, 0, 0], "dir": [1, 0, 0]}], "latency_ms": 3000})",
                   R"({"id": "p0", "edges": [)" + Edge("") + "]}"),
       "sensor.latency_ms"},
      {SessionWith(
           kSensor,
           R"({"id": "p0", "edges": [{"beam": 0, "blocked": true, "flange_velocity": [0, 1, 0]}]})"),
       "edges[0].flange_velocity"},
      {SessionWith(kSensor, R"({"id": "p0", "edges": [)" + Edge("") +
                                R"(, {"beam": 1, "blocked": false}]})"),
       "flange"},
      {SessionWith(kSensor, R"({"id": "p0", "tcp_S": [0, 0, 0], "edges": [)" + Edge("") + "]}"),
       "flange"},
      {SessionWith(kSensor, R"({"id": "p0", "edges": [)" +
                                Edge(R"(, "flange_velocity": [0, 1e6, 0])") + "]}"),
       "edges[0].flange_velocity"},
      {SessionWith(kSensor, R"({"id": "p0", "edges": [{"beam": 2, "blocked": true, "flange": )" +
                                std::string(kPose) + "}]}"),
       "edges[0].beam"},
  };
  for (const auto& c : cases) {
    const StatusOr<Session> s = ParseSession(c.text, "bad.json");
    ASSERT_FALSE(s.ok()) << c.field;
    EXPECT_EQ(s.status().code(), StatusCode::kInvalidInput);
    EXPECT_NE(s.status().message().find("bad.json"), std::string::npos) << s.status().message();
    EXPECT_NE(s.status().message().find(c.field), std::string::npos) << s.status().message();
    if (c.field.rfind("sensor.", 0) != 0) {
      EXPECT_NE(s.status().message().find("p0"), std::string::npos) << s.status().message();
    }
  }
}

}  // namespace
}  // namespace beamcal
