// A pivot calibration (every located TCP at one point of {S}, as a tracked
// pointer pivoting about a fixed point logs it) gives the tool offset and
// the pivot point, names the sensor rotation undetermined, and matches the
// plain least-squares pivot solve [R_i  -I] [t; p] = -p_i.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "core/geometry.h"
#include "estimator/estimate.h"

namespace beamcal {
namespace {

const Eigen::Vector3d kTool(12.0, -7.0, 180.0);
const Eigen::Vector3d kPivotInBase(650.0, 120.0, 300.0);
const Pose kSensor(Eigen::Quaterniond(Eigen::AngleAxisd(0.7,
                                                        Eigen::Vector3d(1, 2, 3).normalized())),
                   Eigen::Vector3d(640.0, 100.0, 260.0));

// `poses` flange orientations tilted up to 30 deg about random axes from
// pointing down; the TCP at the pivot, the flange position off by Gaussian
// noise of `tip_sigma_mm` per axis (a tracker's tip noise). Every tcp_S is
// `tcp_in_sensor`, exactly (the sensor pose is then what puts the pivot at
// kPivotInBase).
Session PivotSession(int poses, double tip_sigma_mm, const Eigen::Vector3d& tcp_in_sensor,
                     std::mt19937_64* rng) {
  Session s;
  s.sensor.sigma_tcp = tip_sigma_mm > 0.0 ? tip_sigma_mm : 0.01;
  s.tools.push_back(Tool{"pointer", 1.0, std::nullopt});
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, tip_sigma_mm);
  const Eigen::Matrix3d down(Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()));
  for (int i = 0; i < poses; ++i) {
    const Eigen::Vector3d axis(u(*rng), u(*rng), 0.3 * u(*rng));
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(30.0 * kDegToRad * std::abs(u(*rng)), axis.normalized()) * down;
    Observation o;
    o.id = "pose-" + std::to_string(i);
    o.tool = "pointer";
    Eigen::Vector3d p = kPivotInBase - r * kTool;
    if (tip_sigma_mm > 0.0) p += Eigen::Vector3d(noise(*rng), noise(*rng), noise(*rng));
    o.base_from_flange = Pose(Eigen::Quaterniond(r), p);
    o.tcp_in_sensor = tcp_in_sensor;
    s.observations.push_back(o);
  }
  return s;
}

// The plain least-squares pivot solve, written out: [R_i  -I] [t; p] = -p_i.
void LeastSquaresPivot(const Session& s, Eigen::Vector3d* tool, Eigen::Vector3d* pivot) {
  const int n = static_cast<int>(s.observations.size());
  Eigen::MatrixXd a(3 * n, 6);
  Eigen::VectorXd b(3 * n);
  for (int i = 0; i < n; ++i) {
    a.block<3, 3>(3 * i, 0) = s.observations[i].base_from_flange.RotationMatrix();
    a.block<3, 3>(3 * i, 3) = -Eigen::Matrix3d::Identity();
    b.segment<3>(3 * i) = -s.observations[i].base_from_flange.translation;
  }
  const Eigen::VectorXd x = a.colPivHouseholderQr().solve(b);
  *tool = x.head<3>();
  *pivot = x.tail<3>();
}

EstimateOptions Options(Method method, bool allow_partial) {
  EstimateOptions options;
  options.method = method;
  options.joint.loss = LossType::kNone;
  options.joint.allow_partial = allow_partial;
  return options;
}

// The least-squares solve is exact in double arithmetic; the estimate
// reaches it to the solver's tolerances.
constexpr double kSameMm = 1e-6;

TEST(PivotTest, TrackerNoiseMatchesTheLeastSquaresPivotSolve) {
  std::mt19937_64 rng(21);
  for (double tip_sigma : {0.5, 2.0}) {
    for (const Eigen::Vector3d& m :
         {Eigen::Vector3d(0.0, 0.0, 0.0), Eigen::Vector3d(3.0, -2.0, 40.0)}) {
      const Session s = PivotSession(1200, tip_sigma, m, &rng);
      Eigen::Vector3d tool, pivot;
      LeastSquaresPivot(s, &tool, &pivot);
      for (Method method : {Method::kJoint, Method::kLinear}) {
        const StatusOr<CalibrationResult> r = Estimate(s, Options(method, true));
        ASSERT_TRUE(r.ok()) << MethodName(method) << ": " << r.status().message();
        EXPECT_EQ(r->rank, 6) << MethodName(method);
        EXPECT_LT((r->tools[0].offset - tool).norm(), kSameMm) << MethodName(method);
        // The pivot point R m + p: the sensor position itself when m = 0.
        EXPECT_LT((r->base_from_sensor * m - pivot).norm(), kSameMm) << MethodName(method);
        ASSERT_EQ(r->unobservable.size(), 1u);
        EXPECT_NE(r->unobservable[0].find("sensor rotation is undetermined"), std::string::npos)
            << r->unobservable[0];
        for (int i = 0; i < 3; ++i) EXPECT_FALSE(r->sensor_rot_sigma_deg[i].has_value());
        if (method == Method::kJoint) {
          for (int i = 0; i < 3; ++i) {
            ASSERT_TRUE(r->tools[0].sigma[i].has_value());
            // 1200 poses, sigma 0.5-2 mm: the tool within 5 of its sigmas.
            EXPECT_NEAR(r->tools[0].offset(i), kTool(i), 5.0 * *r->tools[0].sigma[i]);
          }
          if (m.isZero()) {
            for (int i = 0; i < 3; ++i) EXPECT_TRUE(r->sensor_p_sigma[i].has_value()) << i;
          }
        }
      }
    }
  }
}

TEST(PivotTest, ExactPivotGivesTheToolAndThePivotPoint) {
  std::mt19937_64 rng(22);
  const Session s = PivotSession(40, 0.0, Eigen::Vector3d::Zero(), &rng);
  const StatusOr<CalibrationResult> r = Estimate(s, Options(Method::kJoint, true));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_LT((r->tools[0].offset - kTool).norm(), kSameMm);
  EXPECT_LT((r->base_from_sensor.translation - kPivotInBase).norm(), kSameMm);
}

TEST(PivotTest, WithoutAllowPartialIsUndeterminedWithPivotAdviceAtAnyDeclaredNoise) {
  std::mt19937_64 rng(23);
  Session s = PivotSession(1000, 2.0, Eigen::Vector3d(0.0, 0.0, 40.0), &rng);
  for (double sigma : {2e-3, 2.0, 20.0}) {
    s.sensor.sigma_tcp = sigma;
    for (Method method : {Method::kJoint, Method::kLinear}) {
      const StatusOr<CalibrationResult> r = Estimate(s, Options(method, false));
      ASSERT_FALSE(r.ok());
      EXPECT_EQ(r.status().code(), StatusCode::kUnobservable) << r.status().message();
      EXPECT_NE(r.status().message().find("pivot-like"), std::string::npos) << r.status().message();
      EXPECT_NE(r.status().message().find("translate the flange"), std::string::npos);
      EXPECT_EQ(r.status().message().find("off that line"), std::string::npos);
    }
  }
}

// A real pivot logged by a noisy sensor: the located TCPs scatter by their
// noise alone (1 mm per axis, the flange exact). Their spread determines
// the rotation structurally, but only as noise does: the warning says
// pivot-like, with the advice, rather than only "weakly determined".
TEST(PivotTest, ASensorPivotWithinItsNoiseIsWarnedPivotLike) {
  std::mt19937_64 rng(33);
  Session s = PivotSession(300, 0.0, Eigen::Vector3d(3.0, -2.0, 40.0), &rng);
  s.sensor.sigma_tcp = 1.0;
  std::normal_distribution<double> noise(0.0, 1.0);
  for (Observation& o : s.observations)
    *o.tcp_in_sensor += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  EstimateOptions options;
  const StatusOr<CalibrationResult> r = Estimate(s, options);
  ASSERT_TRUE(r.ok()) << r.status().message();
  bool pivot_like = false;
  for (const std::string& w : r->warnings)
    pivot_like = pivot_like || w.find("pivot-like") != std::string::npos;
  EXPECT_TRUE(pivot_like);
}

}  // namespace
}  // namespace beamcal
