// The robot's pose noise estimated from the residuals (issue 17: a variance
// component per source).
#include "estimator/noise_components.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "bench/fixed_beam_trial.h"
#include "bench/simulation.h"
#include "core/geometry.h"
#include "sim/scenario.h"
#include "tests/synthetic.h"

namespace beamcal {
namespace {

// Per source over many sessions: the estimated variances, and the reported
// standard errors of them.
struct Spread {
  std::vector<double> variance, reported;
  double Mean() const { return Average(variance); }
  double Sd() const {
    const double m = Mean();
    double s = 0.0;
    for (double v : variance) s += (v - m) * (v - m);
    return std::sqrt(s / (variance.size() - 1));
  }
  double RmsReported() const {
    double s = 0.0;
    for (double r : reported) s += r * r;
    return std::sqrt(s / reported.size());
  }
  static double Average(const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s += x;
    return s / v.size();
  }
};

std::map<std::string, Spread> EstimateMany(int sessions, int poses, bool write_sigma,
                                           double* mean_nees) {
  std::mt19937_64 rng(3);
  std::map<std::string, Spread> spread;
  double nees = 0.0;
  for (int trial = 0; trial < sessions; ++trial) {
    const Scenario s = RandomScenario(&rng);
    GeneralMotionOptions g;
    g.poses = poses;
    g.robot = RobotNoise{0.02, 0.005};
    g.write_robot = false;
    g.write_sigma = write_sigma;
    const Session session = MakeGeneralSession(s, g, &rng);
    NoiseComponents c;
    const StatusOr<CalibrationResult> r =
        EstimateJointWithNoiseComponents(session, JointEstimatorOptions(), {}, &c);
    EXPECT_TRUE(r.ok()) << "trial " << trial << ": " << r.status().message();
    if (!r.ok()) continue;
    for (const NoiseComponent& k : c.components) {
      spread[k.name].variance.push_back(k.variance);
      if (k.variance_sigma) spread[k.name].reported.push_back(*k.variance_sigma);
    }
    const Eigen::Vector3d dt = r->tools[0].offset - s.tools[0].tcp_in_flange;
    nees += dt.dot(r->covariance.block<3, 3>(6, 6).inverse() * dt);
  }
  *mean_nees = nees / sessions;
  return spread;
}

// 300 sessions of 24 general poses, sigma_tcp 0.01 mm declared, the robot
// at 0.02 mm and 0.005 deg undeclared. REML is unbiased to first order: the
// mean of each variance is the truth within 4 of its standard errors (the
// spread over the sessions / sqrt(300); the floor at 1e-4 deg clips a few
// rotation estimates upwards, a bias far below that). The reported standard
// error matches the spread within 25% (the sample sd over 300 has about 5%
// error; the variance estimates are skewed); measured 1.005 and 1.131. The
// tool's NEES with the estimated noise is above its 3 dof by the noise
// estimate's own error (measured 3.40; 3.22 at 48 poses): within 20%.
TEST(NoiseComponentsTest, RobotNoiseIsEstimatedWithTruthfulSigmas) {
  constexpr int kSessions = 300;
  double nees = 0.0;
  const std::map<std::string, Spread> spread = EstimateMany(kSessions, 24, true, &nees);
  ASSERT_EQ(spread.count("sensor"), 0u);  // Declared: held.
  const double rotation = 0.005 * kDegToRad;
  for (const auto& [name, truth] : std::map<std::string, double>{
           {"robot.sigma_p", 0.02 * 0.02}, {"robot.sigma_rot_deg", rotation * rotation}}) {
    const Spread& s = spread.at(name);
    ASSERT_EQ(s.variance.size(), size_t{kSessions}) << name;
    std::printf(
        "%s: mean variance %.4g (truth %.4g, %.2f standard errors off), reported sd / "
        "spread %.3f\n",
        name.c_str(), s.Mean(), truth, (s.Mean() - truth) / (s.Sd() / std::sqrt(kSessions)),
        s.RmsReported() / s.Sd());
    EXPECT_NEAR(s.Mean(), truth, 4.0 * s.Sd() / std::sqrt(kSessions)) << name;
    EXPECT_NEAR(s.RmsReported() / s.Sd(), 1.0, 0.25) << name;
  }
  std::printf("tool NEES %.3f (3 dof)\n", nees);
  EXPECT_NEAR(nees, 3.0, 0.2 * 3.0);
}

// Without the sensor's sigma and with every locate at its own pose, the
// sensor's noise and the robot's position noise are both isotropic at each
// located TCP: one covariance, two names. The robot's position is held and
// said to be; the sensor's variance carries both, 0.01^2 + 0.02^2 on
// average (within 4 standard errors), and the rotation is still found.
TEST(NoiseComponentsTest, AnUnknownSensorTakesTheRobotPositionItCannotTellApart) {
  constexpr int kSessions = 100;
  double nees = 0.0;
  const std::map<std::string, Spread> spread = EstimateMany(kSessions, 24, false, &nees);
  const Spread& sensor = spread.at("sensor");
  EXPECT_NEAR(sensor.Mean(), 0.01 * 0.01 + 0.02 * 0.02, 4.0 * sensor.Sd() / std::sqrt(kSessions));
  const Spread& position = spread.at("robot.sigma_p");
  for (double v : position.variance)
    EXPECT_EQ(v, RobotNoise::kMinSigmaMm * RobotNoise::kMinSigmaMm);
  EXPECT_TRUE(position.reported.empty());
  const Spread& rotation = spread.at("robot.sigma_rot_deg");
  const double truth = std::pow(0.005 * kDegToRad, 2);
  EXPECT_NEAR(rotation.Mean(), truth, 4.0 * rotation.Sd() / std::sqrt(kSessions));
}

// A fixed-beam unit's latched edges, each at its own moment of the robot's
// path: 100 random forks, the standard pattern, the path 0.02 mm per axis
// off (undeclared), sigma_edge 0.01 mm declared. The passes keep the tool's
// orientation along each, so the robot's rotation shows little; its
// position does: the mean of sigma_p^2 is the truth within 4 standard
// errors, and the rotation, where the residuals show none, is said to be
// at 0.
TEST(NoiseComponentsTest, AFixedBeamUnitsPathNoiseIsFoundFromItsLatchedEdges) {
  constexpr int kSessions = 100;
  FixedBeamTrialOptions options;
  options.path_mm = 0.02;
  Spread position;
  int rotation_at_zero = 0;
  for (int trial = 0; trial < kSessions; ++trial) {
    StatusOr<TrialSession> t = SimulateFixedBeamTrial(options, 900 + trial);
    ASSERT_TRUE(t.ok()) << t.status().message();
    Session session = t->session;
    ASSERT_TRUE(session.robot.has_value());
    session.robot.reset();
    NoiseComponents c;
    const StatusOr<CalibrationResult> r =
        EstimateJointWithNoiseComponents(session, JointEstimatorOptions(), {}, &c);
    ASSERT_TRUE(r.ok()) << "trial " << trial << ": " << r.status().message();
    ASSERT_EQ(c.components.size(), 2u);
    position.variance.push_back(c.components[0].variance);
    rotation_at_zero += c.components[1].at_floor;
  }
  EXPECT_NEAR(position.Mean(), 0.02 * 0.02, 4.0 * position.Sd() / std::sqrt(kSessions));
  std::printf(
      "fixed-beam path noise: mean sigma_p^2 %.3g (truth 4e-4, sd %.2g); rotation at its floor "
      "in %d of %d\n",
      position.Mean(), position.Sd(), rotation_at_zero, kSessions);
}

// A prior (sensor_height) is a row of known weight beside the sources: it
// adds to the information of the unknowns and to no source's share. The
// components of a session with one are those without it, to the prior's
// small share of the redundancy (1 row of 72).
TEST(NoiseComponentsTest, APriorIsARowOfKnownWeight) {
  std::mt19937_64 rng(8);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.poses = 24;
  g.robot = RobotNoise{0.02, 0.005};
  g.write_robot = false;
  Session session = MakeGeneralSession(s, g, &rng);
  NoiseComponents without, with;
  ASSERT_TRUE(
      EstimateJointWithNoiseComponents(session, JointEstimatorOptions(), {}, &without).ok());
  session.priors.sensor_height = HeightPrior{s.base_from_sensor.translation.z(), 0.01};
  const StatusOr<CalibrationResult> r =
      EstimateJointWithNoiseComponents(session, JointEstimatorOptions(), {}, &with);
  ASSERT_TRUE(r.ok()) << r.status().message();
  for (int k = 0; k < 2; ++k)
    EXPECT_NEAR(with.components[k].variance, without.components[k].variance,
                0.2 * *without.components[k].variance_sigma)
        << with.components[k].name;
}

TEST(NoiseComponentsTest, RefusesASessionThatDeclaresRobotNoise) {
  std::mt19937_64 rng(4);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.robot = RobotNoise{0.02, 0.005};
  const Session session = MakeGeneralSession(s, g, &rng);
  ASSERT_TRUE(session.robot.has_value());
  const StatusOr<CalibrationResult> r =
      EstimateJointWithNoiseComponents(session, JointEstimatorOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
  EXPECT_NE(r.status().message().find("declares the robot's pose noise"), std::string::npos);
}

// The paper's procedure: each locate's edges share the robot's error, which
// they answer nonlinearly (a robot shift per stay, docs/ESTIMATION.md).
// The components from them would be first order (measured over 200 random
// cells: robot.sigma_p 13% low, tool NEES 4.8 for 3): refused, naming the
// way that works; the same session's located TCPs give the components.
TEST(NoiseComponentsTest, AnActuatedSensorsEdgesAreRefusedItsLocatedTcpsAnswered) {
  SimulationOptions o;
  o.scenario = "random";
  o.seed = 7000;
  o.cell.robot_repeatability_mm = 0.02;
  o.cell.robot_repeatability_deg = 0.005;
  const StatusOr<SimulationRun> run = Simulate(o);
  ASSERT_TRUE(run.ok() && run->procedure.status.ok());
  Session session = run->trial.session;
  session.robot.reset();
  JointEstimatorOptions edges;
  edges.measurements = MeasurementKind::kEdges;
  const StatusOr<CalibrationResult> refused = EstimateJointWithNoiseComponents(session, edges);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kInvalidInput);
  EXPECT_NE(refused.status().message().find("method joint"), std::string::npos);
  NoiseComponents c;
  const StatusOr<CalibrationResult> points =
      EstimateJointWithNoiseComponents(session, JointEstimatorOptions(), {}, &c);
  ASSERT_TRUE(points.ok()) << points.status().message();
  EXPECT_EQ(points->method, "joint");
  // One session: each robot variance within 4 of its reported standard
  // errors of the truth.
  ASSERT_EQ(c.components.size(), 2u);
  const double truths[] = {0.02 * 0.02, std::pow(0.005 * kDegToRad, 2)};
  for (int k = 0; k < 2; ++k) {
    ASSERT_TRUE(c.components[k].variance_sigma.has_value()) << c.components[k].name;
    EXPECT_NEAR(c.components[k].variance, truths[k], 4.0 * *c.components[k].variance_sigma)
        << c.components[k].name;
  }
  EXPECT_NE(points->notes.back().second.find("robot.sigma_rot_deg"), std::string::npos);
}

}  // namespace
}  // namespace beamcal
