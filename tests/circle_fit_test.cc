#include "estimator/circle_fit.h"

#include <gtest/gtest.h>

#include <Eigen/QR>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "core/geometry.h"

namespace beamcal {
namespace {

const std::vector<CircleFitMethod> kAllFits = {CircleFitMethod::kKasa, CircleFitMethod::kPratt,
                                               CircleFitMethod::kTaubin, CircleFitMethod::kHyper,
                                               CircleFitMethod::kGeometric};

CircleFitOptions Fit(CircleFitMethod m) {
  CircleFitOptions o;
  o.method = m;
  return o;
}

// n points on an arc of `span_deg` centred on angle `mid_deg`.
Eigen::Matrix2Xd ArcPoints(const Circle& c, double mid_deg, double span_deg, int n) {
  Eigen::Matrix2Xd p(2, n);
  for (int k = 0; k < n; ++k) {
    const double a = (mid_deg + span_deg * (n == 1 ? 0.0 : k / (n - 1.0) - 0.5)) * kDegToRad;
    p.col(k) = c.center + c.radius * Eigen::Vector2d(std::cos(a), std::sin(a));
  }
  return p;
}

TEST(CircleFitTest, ThreePointsByHand) {
  // (0,0), (2,0), (0,2): the right angle at the origin puts the hypotenuse's
  // midpoint (1,1) at the centre, radius sqrt(2). Three points determine the
  // circle, so every fit returns it.
  Eigen::Matrix2Xd p(2, 3);
  p << 0, 2, 0, 0, 0, 2;
  for (CircleFitMethod m : kAllFits) {
    SCOPED_TRACE(CircleFitMethodName(m));
    const StatusOr<CircleFitSummary> f = FitCircle(p, Fit(m));
    ASSERT_TRUE(f.ok()) << f.status().message();
    EXPECT_NEAR(f->circle.center.x(), 1.0, 1e-12);
    EXPECT_NEAR(f->circle.center.y(), 1.0, 1e-12);
    EXPECT_NEAR(f->circle.radius, std::sqrt(2.0), 1e-12);
    EXPECT_LT(f->rms_distance, 1e-12);
  }
}

TEST(CircleFitTest, ExactPointsAreRecoveredOnShortAndFullArcs) {
  // Noise-free points: every fit is exact up to rounding, relative 1e-9 of
  // the radius even for a 300 mm circle seen over 5 degrees (the algebraic
  // fits take the exact-fit path on the singular moment matrix).
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 30; ++trial) {
    const Circle truth{Eigen::Vector2d(500 * u(rng), 500 * u(rng)), 1.0 + 300.0 * (u(rng) + 1.0)};
    for (double span : {5.0, 20.0, 120.0, 315.0}) {
      const Eigen::Matrix2Xd p = ArcPoints(truth, 180.0 * u(rng), span, 7);
      for (CircleFitMethod m : kAllFits) {
        const StatusOr<CircleFitSummary> f = FitCircle(p, Fit(m));
        ASSERT_TRUE(f.ok()) << CircleFitMethodName(m) << ": " << f.status().message();
        EXPECT_LT((f->circle.center - truth.center).norm(), 1e-9 * truth.radius)
            << CircleFitMethodName(m) << " span " << span;
        EXPECT_NEAR(f->circle.radius, truth.radius, 1e-9 * truth.radius);
      }
    }
  }
}

TEST(CircleFitTest, SimilarityInvariance) {
  // The fits depend on the shape of the point set only: rotating, scaling and
  // moving the noisy points moves the fitted circle the same way.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 0.05);
  Eigen::Matrix2Xd p = ArcPoints(Circle{Eigen::Vector2d(3, -4), 50.0}, 30.0, 40.0, 12);
  for (int k = 0; k < p.cols(); ++k) p.col(k) += Eigen::Vector2d(noise(rng), noise(rng));
  const Eigen::Rotation2Dd rot(0.7);
  const double scale = 3.5;
  const Eigen::Vector2d shift(-250.0, 90.0);
  Eigen::Matrix2Xd q(2, p.cols());
  for (int k = 0; k < p.cols(); ++k) q.col(k) = scale * (rot * p.col(k)) + shift;
  for (CircleFitMethod m : kAllFits) {
    const StatusOr<CircleFitSummary> a = FitCircle(p, Fit(m));
    const StatusOr<CircleFitSummary> b = FitCircle(q, Fit(m));
    ASSERT_TRUE(a.ok() && b.ok());
    // The algebraic fits are closed forms: their two answers differ by
    // rounding times the conditioning, well inside 1e-8 mm. The geometric
    // fit is an iteration that also stops where no step lowers the cost,
    // and a minimum can be located only to about sqrt(eps) of its scale
    // (the cost rises by the square of the distance from it, and a rise
    // below eps of the cost is rounding): sqrt(eps) times the radius, 2.6e-6
    // mm here, for each of the two fits.
    const double tolerance =
        m == CircleFitMethod::kGeometric
            ? 2.0 * std::sqrt(std::numeric_limits<double>::epsilon()) * b->circle.radius
            : 1e-8;
    EXPECT_LT((b->circle.center - (scale * (rot * a->circle.center) + shift)).norm(), tolerance)
        << CircleFitMethodName(m);
    EXPECT_NEAR(b->circle.radius, scale * a->circle.radius, tolerance) << CircleFitMethodName(m);
  }
}

TEST(CircleFitTest, KasaIsThePapersEquations8To10) {
  // X = (Y^T Y)^-1 Y^T Z with rows [x y 1] and Z = -(x^2 + y^2), then
  // x_c = -c1/2, y_c = -c2/2, R = sqrt((c1^2 + c2^2 - 4 c3) / 4), on raw
  // (uncentred) noisy coordinates.
  std::mt19937_64 rng(8);
  std::normal_distribution<double> noise(0.0, 0.2);
  Eigen::Matrix2Xd p = ArcPoints(Circle{Eigen::Vector2d(12, 30), 40.0}, 80.0, 60.0, 9);
  for (int k = 0; k < p.cols(); ++k) p.col(k) += Eigen::Vector2d(noise(rng), noise(rng));
  Eigen::MatrixXd y(p.cols(), 3);
  Eigen::VectorXd z(p.cols());
  for (int k = 0; k < p.cols(); ++k) {
    y.row(k) << p(0, k), p(1, k), 1.0;
    z(k) = -p.col(k).squaredNorm();
  }
  const Eigen::Vector3d c = (y.transpose() * y).inverse() * y.transpose() * z;
  const StatusOr<CircleFitSummary> f = FitCircle(p, Fit(CircleFitMethod::kKasa));
  ASSERT_TRUE(f.ok());
  // The normal equations square the condition number (~1e5 here): 1e-8.
  EXPECT_NEAR(f->circle.center.x(), -c(0) / 2, 1e-8);
  EXPECT_NEAR(f->circle.center.y(), -c(1) / 2, 1e-8);
  EXPECT_NEAR(f->circle.radius, std::sqrt((c(0) * c(0) + c(1) * c(1) - 4 * c(2)) / 4), 1e-8);
}

TEST(CircleFitTest, GeometricFitIsAMinimumOfTheDistances) {
  // At the geometric fit the gradient of sum (d_i - r)^2 vanishes, and no
  // algebraic fit has a smaller RMS distance.
  std::mt19937_64 rng(13);
  std::normal_distribution<double> noise(0.0, 0.3);
  Eigen::Matrix2Xd p = ArcPoints(Circle{Eigen::Vector2d(-5, 7), 20.0}, 10.0, 70.0, 15);
  for (int k = 0; k < p.cols(); ++k) p.col(k) += Eigen::Vector2d(noise(rng), noise(rng));
  for (CircleFitMethod seed : {CircleFitMethod::kTaubin, CircleFitMethod::kHyper}) {
    CircleFitOptions o = Fit(CircleFitMethod::kGeometric);
    o.geometric_seed = seed;
    const StatusOr<CircleFitSummary> g = FitCircle(p, o);
    ASSERT_TRUE(g.ok()) << g.status().message();
    EXPECT_GT(g->iterations, 0);
    Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
    for (int k = 0; k < p.cols(); ++k) {
      const Eigen::Vector2d d = p.col(k) - g->circle.center;
      const double e = d.norm() - g->circle.radius;
      gradient += e * Eigen::Vector3d(-d.x() / d.norm(), -d.y() / d.norm(), -1.0);
    }
    EXPECT_LT(gradient.norm(), 1e-9);
    for (CircleFitMethod m : {CircleFitMethod::kKasa, CircleFitMethod::kPratt,
                              CircleFitMethod::kTaubin, CircleFitMethod::kHyper}) {
      EXPECT_LE(g->rms_distance, FitCircle(p, Fit(m))->rms_distance + 1e-15);
    }
  }
}

TEST(CircleFitTest, DegeneratePointSets) {
  Eigen::Matrix2Xd two(2, 2);
  two << 0, 1, 0, 1;
  Eigen::Matrix2Xd line(2, 4);
  line << 0, 1, 2, 3, 0, 2, 4, 6;
  Eigen::Matrix2Xd repeated(2, 3);  // Only two distinct points.
  repeated << 0, 1, 1, 0, 0, 0;
  for (CircleFitMethod m : kAllFits) {
    SCOPED_TRACE(CircleFitMethodName(m));
    for (const Eigen::Matrix2Xd* p : {&two, &line, &repeated}) {
      const StatusOr<CircleFitSummary> f = FitCircle(*p, Fit(m));
      ASSERT_FALSE(f.ok());
      EXPECT_EQ(f.status().code(), StatusCode::kUnobservable);
    }
    // One point seen three times: the circle of radius 0 there.
    Eigen::Matrix2Xd same = Eigen::Vector2d(4.0, -2.0).replicate(1, 3);
    const StatusOr<CircleFitSummary> f = FitCircle(same, Fit(m));
    ASSERT_TRUE(f.ok());
    EXPECT_TRUE(f->coincident);
    EXPECT_EQ(f->circle.radius, 0.0);
    EXPECT_EQ(f->circle.center, Eigen::Vector2d(4.0, -2.0));
  }
}

TEST(CircleFitTest, KcrCovarianceByHandOnAFullCircle) {
  // n evenly spaced points: J^T J = diag(n/2, n/2, n), so the centre has
  // variance 2 sigma^2 / n per axis and the radius sigma^2 / n.
  const int n = 8;
  const double sigma = 0.01;
  const Circle c{Eigen::Vector2d(1, 2), 5.0};
  Eigen::Matrix2Xd p(2, n);
  for (int k = 0; k < n; ++k) {
    const double a = 2 * kPi * k / n;
    p.col(k) = c.center + c.radius * Eigen::Vector2d(std::cos(a), std::sin(a));
  }
  const Eigen::Matrix3d cov = CircleCovariance(p, c, sigma);
  EXPECT_NEAR(cov(0, 0), 2 * sigma * sigma / n, 1e-18);
  EXPECT_NEAR(cov(1, 1), 2 * sigma * sigma / n, 1e-18);
  EXPECT_NEAR(cov(2, 2), sigma * sigma / n, 1e-18);
  EXPECT_NEAR(cov(0, 1), 0.0, 1e-18);
}

TEST(CircleFitTest, KasaIsBiasedOnAShortArcAndHyperAndGeometricAreNot) {
  // A 30-degree arc of radius 50 mm, 50 points, sigma 0.05 mm: short enough
  // that Kasa's essential bias (towards small circles) dominates, long enough
  // that the fits stay in their first-order regime. The standard error of a
  // Monte Carlo mean radius is the KCR sd / sqrt(trials). Kasa's mean error
  // is about -28 standard errors; Hyper and the geometric fit have no
  // essential bias, so theirs must lie within 3 standard errors of zero.
  constexpr int kTrials = 2000;
  constexpr double kSigma = 0.05;
  const Circle truth{Eigen::Vector2d(20.0, -10.0), 50.0};
  const Eigen::Matrix2Xd exact = ArcPoints(truth, 0.0, 30.0, 50);
  const Eigen::Matrix3d kcr = CircleCovariance(exact, truth, kSigma);
  const double sd_radius = std::sqrt(kcr(2, 2));
  const double standard_error = sd_radius / std::sqrt(kTrials);

  for (CircleFitMethod m :
       {CircleFitMethod::kKasa, CircleFitMethod::kHyper, CircleFitMethod::kGeometric}) {
    SCOPED_TRACE(CircleFitMethodName(m));
    std::mt19937_64 rng(77);  // The same noise for every fit.
    std::normal_distribution<double> noise(0.0, kSigma);
    double sum = 0.0, sum_sq = 0.0;
    for (int trial = 0; trial < kTrials; ++trial) {
      Eigen::Matrix2Xd p = exact;
      for (int k = 0; k < p.cols(); ++k) p.col(k) += Eigen::Vector2d(noise(rng), noise(rng));
      const StatusOr<CircleFitSummary> f = FitCircle(p, Fit(m));
      ASSERT_TRUE(f.ok()) << f.status().message();
      const double e = f->circle.radius - truth.radius;
      sum += e;
      sum_sq += e * e;
    }
    const double mean = sum / kTrials;
    const double sd = std::sqrt(sum_sq / kTrials - mean * mean);
    std::printf(
        "%-9s mean radius error %+.4f mm = %+.1f standard errors (%.4f), sd "
        "%.4f "
        "(KCR %.4f)\n",
        CircleFitMethodName(m), mean, mean / standard_error, standard_error, sd, sd_radius);
    if (m == CircleFitMethod::kKasa) {
      EXPECT_LT(mean, -10.0 * standard_error);
    } else {
      EXPECT_LT(std::abs(mean), 3.0 * standard_error);
    }
    // Every fit attains the KCR bound to first order: the sample sd of 2000
    // trials has a relative standard error of 1.6 %; allow 10 %.
    EXPECT_NEAR(sd / sd_radius, 1.0, 0.10);
  }
}

// Where the fits' biases are large: a full circle of radius 10 mm, sigma
// 0.5 mm. Al-Sharadqah & Chernov (2009) give the essential radius bias of
// each fit on a full circle: Pratt 2 sigma^2 / R (0.05 mm), Taubin
// sigma^2 / R (0.025 mm), the geometric fit sigma^2 / (2 R) (0.0125 mm) and
// Hyper none. Each Monte Carlo mean must lie within 3 standard errors of its
// own theory; the standard error (about 0.0008 mm: the radius sd is
// sigma / sqrt(n) = 0.05 mm over sqrt(4000) trials) separates neighbouring
// theories by 15 or more, so a Hyper fit with Pratt's constraint or a
// mis-scaled one fails. The non-essential terms are O(sigma^2 / (n R)) =
// 0.00025 mm at n = 100, and the next order O(sigma^4 / R^3) = 6e-5 mm.
TEST(CircleFitTest, RadiusBiasOfEachFitOnANoisyFullCircleIsItsTheory) {
  constexpr int kTrials = 4000;
  constexpr int kPoints = 100;
  constexpr double kSigma = 0.5;
  const Circle truth{Eigen::Vector2d(3.0, -4.0), 10.0};
  const double unit = kSigma * kSigma / truth.radius;
  const Eigen::Matrix2Xd exact = ArcPoints(truth, 0.0, 360.0 * (kPoints - 1) / kPoints, kPoints);
  const double standard_error = std::sqrt(CircleCovariance(exact, truth, kSigma)(2, 2) / kTrials);
  const struct {
    CircleFitMethod method;
    double bias;
  } fits[] = {{CircleFitMethod::kPratt, 2.0 * unit},
              {CircleFitMethod::kTaubin, unit},
              {CircleFitMethod::kGeometric, 0.5 * unit},
              {CircleFitMethod::kHyper, 0.0}};
  for (const auto& fit : fits) {
    SCOPED_TRACE(CircleFitMethodName(fit.method));
    std::mt19937_64 rng(1801);  // The same noise for every fit.
    std::normal_distribution<double> noise(0.0, kSigma);
    double sum = 0.0;
    for (int trial = 0; trial < kTrials; ++trial) {
      Eigen::Matrix2Xd p = exact;
      for (int k = 0; k < p.cols(); ++k) p.col(k) += Eigen::Vector2d(noise(rng), noise(rng));
      const StatusOr<CircleFitSummary> f = FitCircle(p, Fit(fit.method));
      ASSERT_TRUE(f.ok()) << f.status().message();
      sum += f->circle.radius - truth.radius;
    }
    const double mean = sum / kTrials;
    std::printf("%-9s mean radius error %+.5f mm, theory %+.5f mm, standard error %.5f mm\n",
                CircleFitMethodName(fit.method), mean, fit.bias, standard_error);
    EXPECT_NEAR(mean, fit.bias, 3.0 * standard_error);
  }
}

// Exact points of small circles far from the origin (after the paper's
// reorientation the small circle can be micrometres wide at x = 600 mm):
// rounding leaves the constrained fits' wanted eigenvalue at ~0 of either
// sign, and every fit must still return the circle.
TEST(CircleFitTest, ExactSmallCirclesFarFromTheOrigin) {
  for (double radius : {1e-5, 4.4e-5, 1e-3, 1.0}) {
    Eigen::Matrix2Xd p(2, 8);
    for (int i = 0; i < 8; ++i)
      p.col(i) = Eigen::Vector2d(600.0, 150.0) +
                 radius * Eigen::Vector2d(std::cos(0.785 * i), std::sin(0.785 * i));
    for (CircleFitMethod m :
         {CircleFitMethod::kKasa, CircleFitMethod::kPratt, CircleFitMethod::kTaubin,
          CircleFitMethod::kHyper, CircleFitMethod::kGeometric}) {
      CircleFitOptions options;
      options.method = m;
      const StatusOr<CircleFitSummary> fit = FitCircle(p, options);
      ASSERT_TRUE(fit.ok()) << CircleFitMethodName(m) << " " << radius << ": "
                            << fit.status().message();
      // Coordinates near 600 carry rounding of ~1e-13 mm.
      EXPECT_NEAR(fit->circle.radius, radius, 1e-9) << CircleFitMethodName(m) << " " << radius;
      EXPECT_NEAR((fit->circle.center - Eigen::Vector2d(600.0, 150.0)).norm(), 0.0, 1e-9)
          << CircleFitMethodName(m);
    }
  }
}

}  // namespace
}  // namespace beamcal
