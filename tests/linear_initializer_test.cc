#include "estimator/linear_initializer.h"

#include <gtest/gtest.h>

#include <random>
#include <string>

#include "core/geometry.h"
#include "sim/scenario.h"
#include "sim/synthetic.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

// Noise-free data solve the linear system exactly; what is left is rounding
// of coordinates of a few hundred mm.
constexpr double kExactMm = 1e-8;
constexpr double kExactDeg = 1e-8;

Observation Located(const std::string& id, const Pose& flange, const Eigen::Vector3d& tcp_s) {
  Observation o;
  o.id = id;
  o.tool = "pin";
  o.base_from_flange = flange;
  o.tcp_in_sensor = tcp_s;
  return o;
}

Session PinSession() {
  Session s;
  s.tools.push_back(Tool{"pin", 1.0, std::nullopt});
  return s;
}

void ExpectTruth(const LinearEstimate& e, const Pose& sensor, const Eigen::Vector3d& t) {
  EXPECT_TRUE(e.determined);
  EXPECT_LT(
      RotationErrorDeg(e.parameters.base_from_sensor.RotationMatrix(), sensor.RotationMatrix()),
      kExactDeg);
  EXPECT_LT((e.parameters.base_from_sensor.translation - sensor.translation).norm(), kExactMm);
  EXPECT_LT((e.parameters.tcp_in_flange[0] - t).norm(), kExactMm) << e.parameters.tcp_in_flange[0];
}

// Sensor unrotated at (100, 0, 0), tool t = (0, 0, 10): tcp_S = R_F t + p_F -
// (100, 0, 0), by hand for five flange poses about two axes.
TEST(LinearInitializerTest, FivePosesByHand) {
  Session s = PinSession();
  const Eigen::Quaterniond identity = Eigen::Quaterniond::Identity();
  s.observations = {
      Located("a", Pose(identity, Eigen::Vector3d(0, 0, 0)), Eigen::Vector3d(-100, 0, 10)),
      // Rx(90) takes z to -y.
      Located("b", Pose(Eigen::Quaterniond(RotX(kPi / 2)), Eigen::Vector3d(0, 0, 0)),
              Eigen::Vector3d(-100, -10, 0)),
      // Ry(90) takes z to x.
      Located("c", Pose(Eigen::Quaterniond(RotY(kPi / 2)), Eigen::Vector3d(0, 0, 0)),
              Eigen::Vector3d(-90, 0, 0)),
      Located("d", Pose(identity, Eigen::Vector3d(5, 0, 0)), Eigen::Vector3d(-95, 0, 10)),
      Located("e", Pose(Eigen::Quaterniond(RotZ(kPi / 2)), Eigen::Vector3d(0, 5, 0)),
              Eigen::Vector3d(-100, 5, 10)),
  };
  const StatusOr<LinearEstimate> e = LinearInitialize(s, LocatedPoints(s));
  ASSERT_TRUE(e.ok()) << e.status().message();
  ExpectTruth(*e, Pose(identity, Eigen::Vector3d(100, 0, 0)), Eigen::Vector3d(0, 0, 10));
}

TEST(LinearInitializerTest, NoiseFreeGeneralMotionsOfRandomCellsAreExact) {
  std::mt19937_64 rng(1801);
  GeneralMotionOptions motions;
  motions.sigma = Eigen::Vector3d::Zero();
  for (int cell = 0; cell < 10; ++cell) {
    const Scenario scenario = RandomScenario(&rng);
    const Session s = MakeGeneralSession(scenario, motions, &rng);
    const StatusOr<LinearEstimate> e = LinearInitialize(s, LocatedPoints(s));
    ASSERT_TRUE(e.ok()) << e.status().message();
    ExpectTruth(*e, scenario.base_from_sensor, scenario.tools[0].tcp_in_flange);
  }
}

// One circle in a plane of {S} (coplanar points): the two in-plane columns
// of R are solved for and the third completed.
TEST(LinearInitializerTest, NoiseFreeCoplanarPointsAreExact) {
  std::mt19937_64 rng(18);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Scenario paper = PaperScenario();
  Session s = paper.SessionSkeleton();
  for (int j = 0; j < 8; ++j) {
    const Eigen::Vector3d tcp_s(15.0 * std::cos(j), 15.0 * std::sin(j), 40.0);
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const Eigen::Quaterniond rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.4 * u(rng), axis)) *
                                        paper.start_base_from_flange.rotation;
    s.observations.push_back(PointObservation(paper, FlangeForTcp(paper, rotation, tcp_s),
                                              "c" + std::to_string(j), Eigen::Vector3d::Zero(),
                                              &rng));
  }
  const StatusOr<LinearEstimate> e = LinearInitialize(s, LocatedPoints(s));
  ASSERT_TRUE(e.ok()) << e.status().message();
  ExpectTruth(*e, paper.base_from_sensor, paper.tools[0].tcp_in_flange);
}

// U diag(1, 1, det(U V^T)) V^T: the nearest rotation, never a reflection.
TEST(LinearInitializerTest, ProjectionOntoSO3ByHand) {
  // A scaled rotation projects onto the rotation.
  const Eigen::Matrix3d r = RotZ(kPi / 6) * RotX(0.3);
  EXPECT_LT((ProjectToRotation(2.5 * r) - r).cwiseAbs().maxCoeff(), 1e-15);
  // diag(3, 2, -1) = U S V^T with U = I, S = diag(3, 2, 1), V = diag(1, 1, -1):
  // det(U V^T) = -1 flips the smallest direction back, giving I (the nearest
  // orthogonal matrix, diag(1, 1, -1), is a reflection).
  EXPECT_LT((ProjectToRotation(Eigen::Vector3d(3, 2, -1).asDiagonal().toDenseMatrix()) -
             Eigen::Matrix3d::Identity())
                .cwiseAbs()
                .maxCoeff(),
            1e-15);
  // On noisy data the first step's free 3x3 is not a rotation; the estimate is.
  std::mt19937_64 rng(5);
  GeneralMotionOptions motions;
  motions.sigma = Eigen::Vector3d::Constant(0.05);
  const Session s = MakeGeneralSession(PaperScenario(), motions, &rng);
  const StatusOr<LinearEstimate> e = LinearInitialize(s, LocatedPoints(s));
  ASSERT_TRUE(e.ok()) << e.status().message();
  const Eigen::Matrix3d rotation = e->parameters.base_from_sensor.RotationMatrix();
  EXPECT_LT((rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(),
            1e-12);
  EXPECT_NEAR(rotation.determinant(), 1.0, 1e-12);
}

TEST(LinearInitializerTest, DegenerateInputs) {
  std::mt19937_64 rng(7);
  const Scenario paper = PaperScenario();
  const Eigen::Vector3d start_tcp = TrueTcpInSensor(paper, paper.start_base_from_flange);
  auto session_of = [&](const std::vector<Pose>& flanges) {
    Session s = paper.SessionSkeleton();
    for (size_t j = 0; j < flanges.size(); ++j)
      s.observations.push_back(PointObservation(paper, flanges[j], "o" + std::to_string(j),
                                                Eigen::Vector3d::Zero(), &rng));
    return s;
  };
  const Eigen::Quaterniond start = paper.start_base_from_flange.rotation;
  auto rotated = [&](const Eigen::Vector3d& axis, double angle, const Eigen::Vector3d& tcp) {
    return FlangeForTcp(paper, Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis)) * start, tcp);
  };

  // Fewer than 3 located TCPs.
  Session two =
      session_of({paper.start_base_from_flange,
                  rotated(Eigen::Vector3d::UnitX(), 0.2, start_tcp + Eigen::Vector3d(5, 0, 0))});
  EXPECT_EQ(LinearInitialize(two, LocatedPoints(two)).status().code(), StatusCode::kUnobservable);

  // A pivot: every TCP at one point of the sensor. The rotation is not
  // determined (the identity stands in), but the tool offset and the pivot
  // point p + R m in {B} are, exactly from noise-free data.
  std::vector<Pose> pivot;
  for (int j = 0; j < 6; ++j)
    pivot.push_back(rotated(Eigen::Vector3d(1, j, 2).normalized(), 0.1 * j, start_tcp));
  const Session p = session_of(pivot);
  const StatusOr<LinearEstimate> on_a_point = LinearInitialize(p, LocatedPoints(p));
  ASSERT_TRUE(on_a_point.ok()) << on_a_point.status().message();
  const Pose& sensor = on_a_point->parameters.base_from_sensor;
  const Eigen::Vector3d pivot_in_base =
      paper.base_from_sensor.translation + paper.base_from_sensor.RotationMatrix() * start_tcp;
  EXPECT_LT((sensor.translation + sensor.RotationMatrix() * start_tcp - pivot_in_base).norm(),
            kExactMm);
  EXPECT_LT((on_a_point->parameters.tcp_in_flange[0] - paper.tools[0].tcp_in_flange).norm(),
            kExactMm);

  // Pure translations: t and p_S inseparable, the solution is not determined.
  std::vector<Pose> translations;
  for (int j = 0; j < 6; ++j)
    translations.push_back(
        rotated(Eigen::Vector3d::UnitZ(), 0.0,
                start_tcp + Eigen::Vector3d(4.0 * (j % 3), 3.0 * (j % 2), 2.0 * j)));
  const Session t = session_of(translations);
  const StatusOr<LinearEstimate> translated = LinearInitialize(t, LocatedPoints(t));
  ASSERT_TRUE(translated.ok()) << translated.status().message();
  EXPECT_FALSE(translated->determined);

  // Rotations about one axis (z of {B}) only: t along it is not determined.
  std::vector<Pose> one_axis;
  for (int j = 0; j < 6; ++j)
    one_axis.push_back(rotated(Eigen::Vector3d::UnitZ(), 0.15 * j,
                               start_tcp + Eigen::Vector3d(3.0 * j, -2.0 * j, (j % 2) * 4.0)));
  const Session a = session_of(one_axis);
  const StatusOr<LinearEstimate> about_one_axis = LinearInitialize(a, LocatedPoints(a));
  ASSERT_TRUE(about_one_axis.ok()) << about_one_axis.status().message();
  EXPECT_FALSE(about_one_axis->determined);

  // Observations without a located TCP are left out, not read.
  std::mt19937_64 general_rng(9);
  GeneralMotionOptions motions;
  motions.sigma = Eigen::Vector3d::Zero();
  Session g = MakeGeneralSession(paper, motions, &general_rng);
  std::vector<std::optional<Eigen::Vector3d>> points = LocatedPoints(g);
  points[3].reset();
  const StatusOr<LinearEstimate> without_one = LinearInitialize(g, points);
  ASSERT_TRUE(without_one.ok()) << without_one.status().message();
  ExpectTruth(*without_one, paper.base_from_sensor, paper.tools[0].tcp_in_flange);
}

}  // namespace
}  // namespace beamcal
