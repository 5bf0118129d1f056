#include <gtest/gtest.h>

#include <random>

#include "ceres/autodiff_cost_function.h"
#include "ceres/gradient_checker.h"
#include "ceres/manifold.h"
#include "residuals/edge_error.h"
#include "residuals/point_error.h"
#include "residuals/prior_error.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

// Parameter storage in the layout the functors expect.
struct Params {
  double q[4] = {0, 0, 0, 1};  // x, y, z, w.
  double p[3] = {0, 0, 0};
  double t[3] = {0, 0, 0};
  double r[1] = {1.0};
  void SetRotation(const Eigen::Quaterniond& rotation) {
    Eigen::Map<Eigen::Quaterniond>{q} = rotation;
  }
};

TEST(TcpPointErrorTest, ZeroAtTheTruthByHand) {
  // Flange at (1, 2, 3) unrotated, tool 5 mm along z: TCP at (1, 2, 8) in {B}.
  // Sensor rotated 90 deg about z at (10, 0, 0): c_S = Rz(-90) (-9, 2, 8) = (2, 9, 8).
  Params x;
  x.SetRotation(Eigen::Quaterniond(RotZ(kPi / 2)));
  x.p[0] = 10.0;
  x.t[2] = 5.0;
  const TcpPointError exact(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 2, 3),
                            Eigen::Vector3d(2, 9, 8), Eigen::Vector3d::Constant(0.01));
  double r[3];
  ASSERT_TRUE(exact(x.q, x.p, x.t, r));
  EXPECT_NEAR(r[0], 0.0, 1e-12);
  EXPECT_NEAR(r[1], 0.0, 1e-12);
  EXPECT_NEAR(r[2], 0.0, 1e-12);
}

TEST(TcpPointErrorTest, WhitenedPerAxis) {
  // Measured 1 mm low in y and 0.5 mm high in z, sigmas (0.01, 0.02, 0.05):
  // residual (0, 1 / 0.02, -0.5 / 0.05).
  Params x;
  x.t[2] = 5.0;
  const TcpPointError e(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(),
                        Eigen::Vector3d(0, -1, 5.5), Eigen::Vector3d(0.01, 0.02, 0.05));
  double r[3];
  ASSERT_TRUE(e(x.q, x.p, x.t, r));
  EXPECT_NEAR(r[0], 0.0, 1e-12);
  EXPECT_NEAR(r[1], 50.0, 1e-9);
  EXPECT_NEAR(r[2], -10.0, 1e-9);
}

// Ball of radius 1 with its centre 0.8 above the beam plane: a y scan of beam
// 0 (along x) meets it at y = +-0.6, where |(0, 0.6, 0.8)| = 1.
TEST(BeamEdgeErrorTest, ZeroOnTheBallByHand) {
  Params x;
  x.t[2] = 0.8;
  x.r[0] = 1.0;
  for (double y : {0.6, -0.6}) {
    const BeamEdgeError e(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(),
                          SensorAxes{0.0, y, 0.0, 0.0}, BeamLineAtDeg(0.0), 0.0, ScanAxis::kY,
                          0.01);
    double r;
    ASSERT_TRUE(e(x.q, x.p, x.t, x.r, &r));
    EXPECT_NEAR(r, 0.0, 1e-12) << y;
  }
}

TEST(BeamEdgeErrorTest, BeamWidthAndThetaByHand) {
  // theta = 90 deg turns beam 0 onto y_S; the TCP at (0.6, 0, 0.8) is 1 from
  // it; with radius 0.9 and width 0.2 the edge distance is 1 as well.
  Params x;
  x.t[0] = 0.6;
  x.t[2] = 0.8;
  x.r[0] = 0.9;
  const BeamEdgeError e(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(),
                        SensorAxes{0.0, 0.0, 0.0, 90.0}, BeamLineAtDeg(0.0), 0.1,
                        ScanAxis::kUnknown, 0.01);
  double r;
  ASSERT_TRUE(e(x.q, x.p, x.t, x.r, &r));
  EXPECT_NEAR(r, 0.0, 1e-12);
}

TEST(BeamEdgeErrorTest, ResidualIsTheEdgeShiftAlongTheScan) {
  // An edge recorded delta further along its y scan than the ball's true edge
  // (y = 0.6) gives the residual delta / sigma exactly, for small and large
  // shifts alike (the first-order form would be off by ~delta^2 / sigma).
  Params x;
  x.t[2] = 0.8;
  for (double delta : {1e-4, -2e-4, 0.05, -0.1}) {
    const BeamEdgeError e(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(),
                          SensorAxes{0.0, 0.6 + delta, 0.0, 0.0}, BeamLineAtDeg(0.0), 0.0,
                          ScanAxis::kY, 0.01);
    double r;
    ASSERT_TRUE(e(x.q, x.p, x.t, x.r, &r));
    EXPECT_NEAR(r, delta / 0.01, 1e-10) << delta;
  }
  // In distance units (no scan axis) the same shift counts g = 0.6 times.
  const BeamEdgeError unknown(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(),
                              SensorAxes{0.0, 0.6 + 1e-4, 0.0, 0.0}, BeamLineAtDeg(0.0), 0.0,
                              ScanAxis::kUnknown, 0.01);
  double r;
  ASSERT_TRUE(unknown(x.q, x.p, x.t, x.r, &r));
  EXPECT_NEAR(r, 0.6 * 1e-4 / 0.01, 1e-4);
}

TEST(BeamEdgeErrorTest, TcpOnTheBeamLineGivesAFiniteResidual) {
  // The TCP exactly on beam 0 (distance 0): no division by zero; the
  // residual is -R / (sigma kMinScanGain), R = 1.
  Params x;
  const BeamEdgeError e(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(),
                        SensorAxes{0.0, 0.0, 0.0, 0.0}, BeamLineAtDeg(0.0), 0.0, ScanAxis::kY,
                        0.01);
  double r;
  ASSERT_TRUE(e(x.q, x.p, x.t, x.r, &r));
  EXPECT_DOUBLE_EQ(r, -1.0 / (0.01 * BeamEdgeError::kMinScanGain));
}

TEST(SensorHeightPriorErrorTest, ByHand) {
  const SensorHeightPriorError e(250.0, 0.5);
  const double p[3] = {1.0, 2.0, 251.0};
  double r;
  ASSERT_TRUE(e(p, &r));
  EXPECT_DOUBLE_EQ(r, 2.0);
}

// Autodiff Jacobians against numeric differences at random poses, with the
// quaternion on its manifold. The checker's Ridders differences start at a
// step of 1e-2 relative by default, which at a 300 mm lever moves the TCP by
// millimetres, across the edge functor's gain floor; start at 1e-6 instead.
class GradientCheckTest : public ::testing::Test {
 protected:
  void Check(const ceres::CostFunction* cost, const std::vector<const ceres::Manifold*>& manifolds,
             const std::vector<double*>& parameters) {
    ceres::NumericDiffOptions numeric;
    numeric.ridders_relative_initial_step_size = 1e-6;
    ceres::GradientChecker checker(cost, &manifolds, numeric);
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(parameters.data(), 1e-6, &results)) << results.error_log;
  }
  ceres::EigenQuaternionManifold quaternion_;
};

// The analytic cost functions against their autodiff references: residuals
// and Jacobians in the ambient coordinates (both differentiate the same
// function of the quaternion's four numbers) agree to rounding.
void ExpectSameAsAutoDiff(const ceres::CostFunction& analytic, const ceres::CostFunction& autodiff,
                          const std::vector<double*>& parameters) {
  const int m = analytic.num_residuals();
  ASSERT_EQ(m, autodiff.num_residuals());
  const std::vector<int32_t>& sizes = analytic.parameter_block_sizes();
  ASSERT_EQ(sizes, autodiff.parameter_block_sizes());
  std::vector<std::vector<double>> ja(sizes.size()), jb(sizes.size());
  std::vector<double*> pa, pb;
  for (size_t i = 0; i < sizes.size(); ++i) {
    ja[i].resize(m * sizes[i]);
    jb[i].resize(m * sizes[i]);
    pa.push_back(ja[i].data());
    pb.push_back(jb[i].data());
  }
  std::vector<double> ra(m), rb(m);
  ASSERT_TRUE(analytic.Evaluate(parameters.data(), ra.data(), pa.data()));
  ASSERT_TRUE(autodiff.Evaluate(parameters.data(), rb.data(), pb.data()));
  // Both rotate lever arms of up to ~1000 mm, in different orders: rounding of
  // 1e-16 x 1000 mm, whitened at sigma 0.01 mm and summed over a few terms, is
  // about 1e-11; residuals agree to 1e-9 (1e-11 mm).
  for (int k = 0; k < m; ++k) EXPECT_NEAR(ra[k], rb[k], 1e-9);
  for (size_t i = 0; i < sizes.size(); ++i) {
    double scale = 1.0;
    for (double v : jb[i]) scale = std::max(scale, std::abs(v));
    // Rounding of sums of products of lever-arm-sized terms: 1e-12 relative
    // to the block's largest entry, with room.
    for (size_t k = 0; k < jb[i].size(); ++k)
      EXPECT_NEAR(ja[i][k], jb[i][k], 1e-10 * scale) << "block " << i << " entry " << k;
  }
}

// Sensor axes that put the TCP (at tcp_in_sensor) at tcp_in_beam in the beam
// frame of axes angle theta_deg.
SensorAxes AxesPlacing(const Eigen::Vector3d& tcp_in_sensor, const Eigen::Vector3d& tcp_in_beam,
                       double theta_deg) {
  const Eigen::Vector3d position = tcp_in_sensor - RotZ(theta_deg * kDegToRad) * tcp_in_beam;
  return SensorAxes{position.x(), position.y(), position.z(), theta_deg};
}

TEST_F(GradientCheckTest, AllFunctorsAtRandomPoses) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 10; ++trial) {
    Params x;
    x.SetRotation(RandomRotation(&rng));
    for (int i = 0; i < 3; ++i) {
      x.p[i] = 100.0 * u(rng);
      x.t[i] = 200.0 * u(rng);
    }
    const Eigen::Quaterniond flange = RandomRotation(&rng);
    const Eigen::Vector3d flange_position(300 * u(rng), 300 * u(rng), 300 * u(rng));
    const Eigen::Vector3d located(u(rng), u(rng), u(rng)), sigma(0.01, 0.02, 0.03);
    std::unique_ptr<ceres::CostFunction> point(
        TcpPointError::Create(flange, flange_position, located, sigma));
    Check(point.get(), {&quaternion_, nullptr, nullptr}, {x.q, x.p, x.t});
    std::unique_ptr<ceres::CostFunction> point_autodiff(
        TcpPointError::CreateAutoDiff(flange, flange_position, located, sigma));
    ExpectSameAsAutoDiff(*point, *point_autodiff, {x.q, x.p, x.t});

    const Eigen::Vector3d tcp_in_sensor = Eigen::Map<Eigen::Quaterniond>(x.q).conjugate() *
                                          (flange * Eigen::Map<Eigen::Vector3d>(x.t) +
                                           flange_position - Eigen::Map<Eigen::Vector3d>(x.p));
    const double beam_deg = 45.0 + 90.0 * u(rng), theta_deg = 180.0 * u(rng);
    const double b = beam_deg * kDegToRad;
    const Eigen::Vector3d normal(-std::sin(b), std::cos(b), 0.0),
        along(std::cos(b), std::sin(b), 0.0);
    // Every branch of the edge residual (ball of radius x.r = 1), the TCP at
    // height h above the beam plane and rho from the beam line in it:
    // - an edge, h = 0.9, rho 0.05 beyond the ball's section (so that the
    //   residual is not zero), every scan axis;
    // - the gain floor, h = 0.01 with a z scan (|b| / |v| = 0.01 < 0.05);
    // - no root, h = 0.5 and rho = 1.2 with a z scan (the scan passes beside
    //   the ball: D = h^2 - (rho^2 + h^2 - 1) < 0, gain 0.38).
    struct Place {
      double h, rho;
      std::vector<ScanAxis> scans;
    };
    const double section = std::sqrt(1.0 - 0.81);
    for (const Place& place :
         {Place{
              0.9, section + 0.05, {ScanAxis::kX, ScanAxis::kY, ScanAxis::kZ, ScanAxis::kUnknown}},
          Place{0.01, 1.05, {ScanAxis::kZ}}, Place{0.5, 1.2, {ScanAxis::kZ}}}) {
      const Eigen::Vector3d tcp_in_beam =
          place.rho * normal + 5.0 * u(rng) * along + Eigen::Vector3d(0, 0, place.h);
      const SensorAxes axes = AxesPlacing(tcp_in_sensor, tcp_in_beam, theta_deg);
      for (ScanAxis scan : place.scans) {
        std::unique_ptr<ceres::CostFunction> edge(BeamEdgeError::Create(
            flange, flange_position, axes, BeamLineAtDeg(beam_deg), 0.0, scan, 0.01));
        Check(edge.get(), {&quaternion_, nullptr, nullptr, nullptr}, {x.q, x.p, x.t, x.r});
        std::unique_ptr<ceres::CostFunction> edge_autodiff(BeamEdgeError::CreateAutoDiff(
            flange, flange_position, axes, BeamLineAtDeg(beam_deg), 0.0, scan, 0.01));
        ExpectSameAsAutoDiff(*edge, *edge_autodiff, {x.q, x.p, x.t, x.r});
        // With the edge lag (a lag of a few sigma_edge), either transition.
        double lag[1] = {0.03};
        for (bool blocked : {true, false}) {
          std::unique_ptr<ceres::CostFunction> lagged(BeamEdgeLagError::Create(
              flange, flange_position, axes, BeamLineAtDeg(beam_deg), 0.0, scan, blocked, 0.01));
          Check(lagged.get(), {&quaternion_, nullptr, nullptr, nullptr, nullptr},
                {x.q, x.p, x.t, x.r, lag});
          std::unique_ptr<ceres::CostFunction> lagged_autodiff(BeamEdgeLagError::CreateAutoDiff(
              flange, flange_position, axes, BeamLineAtDeg(beam_deg), 0.0, scan, blocked, 0.01));
          ExpectSameAsAutoDiff(*lagged, *lagged_autodiff, {x.q, x.p, x.t, x.r, lag});
        }
      }
    }
  }
  std::unique_ptr<ceres::CostFunction> prior(SensorHeightPriorError::Create(250.0, 0.02));
  Params x;
  x.p[2] = 249.0;
  Check(prior.get(), {nullptr}, {x.p});
}

TEST(BeamEdgeErrorTest, AnalyticJacobianIsFiniteOnTheBeamLine) {
  // The TCP exactly on beam 0: |v| has no derivative there (the autodiff
  // reference gives NaN); the analytic Jacobian stays finite.
  Params x;
  const BeamEdgeError e(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero(),
                        SensorAxes{0.0, 0.0, 0.0, 0.0}, BeamLineAtDeg(0.0), 0.0, ScanAxis::kY,
                        0.01);
  double q[4], p[3], t[3], r[1];
  double* jacobians[4] = {q, p, t, r};
  const double* parameters[4] = {x.q, x.p, x.t, x.r};
  double residual;
  ASSERT_TRUE(e.Evaluate(parameters, &residual, jacobians));
  EXPECT_DOUBLE_EQ(residual, -1.0 / (0.01 * BeamEdgeError::kMinScanGain));
  for (double* j : jacobians)
    for (int i = 0; i < (j == q ? 4 : j == r ? 1 : 3); ++i) EXPECT_TRUE(std::isfinite(j[i]));
  EXPECT_DOUBLE_EQ(r[0], -1.0 / (0.01 * BeamEdgeError::kMinScanGain));
}

}  // namespace
}  // namespace beamcal
