#include "estimator/chi_square.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "glog/logging.h"

namespace beamcal {
namespace {

constexpr int kMaxTerms = 10000;
constexpr double kEpsilon = 1e-15;

// P(a, x) by its series, for x < a + 1.
double GammaPSeries(double a, double x) {
  double term = 1.0 / a, sum = term;
  for (int n = 1; n < kMaxTerms; ++n) {
    term *= x / (a + n);
    sum += term;
    if (std::abs(term) < std::abs(sum) * kEpsilon) break;
  }
  return sum * std::exp(-x + a * std::log(x) - std::lgamma(a));
}

// Q(a, x) by its continued fraction (modified Lentz), for x >= a + 1.
double GammaQFraction(double a, double x) {
  constexpr double kTiny = 1e-300;
  double b = x + 1.0 - a, c = 1.0 / kTiny, d = 1.0 / b, h = d;
  for (int i = 1; i < kMaxTerms; ++i) {
    const double an = -i * (i - a);
    b += 2.0;
    d = an * d + b;
    if (std::abs(d) < kTiny) d = kTiny;
    c = b + an / c;
    if (std::abs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double delta = d * c;
    h *= delta;
    if (std::abs(delta - 1.0) < kEpsilon) break;
  }
  return std::exp(-x + a * std::log(x) - std::lgamma(a)) * h;
}

}  // namespace

double RegularizedGammaP(double a, double x) {
  CHECK(a > 0.0 && x >= 0.0) << "a " << a << " x " << x;
  if (x == 0.0) return 0.0;
  if (std::isinf(x)) return 1.0;
  return x < a + 1.0 ? GammaPSeries(a, x) : 1.0 - GammaQFraction(a, x);
}

double RegularizedGammaQ(double a, double x) {
  CHECK(a > 0.0 && x >= 0.0) << "a " << a << " x " << x;
  if (x == 0.0) return 1.0;
  if (std::isinf(x)) return 0.0;
  return x < a + 1.0 ? 1.0 - GammaPSeries(a, x) : GammaQFraction(a, x);
}

double ChiSquareCdf(double x, double dof) {
  return x <= 0.0 ? 0.0 : RegularizedGammaP(0.5 * dof, 0.5 * x);
}

double ChiSquareSurvival(double x, double dof) {
  return x <= 0.0 ? 1.0 : RegularizedGammaQ(0.5 * dof, 0.5 * x);
}

namespace {

double InverseCdfByBisection(double probability, double dof) {
  // The CDF is increasing: bracket, then bisect to relative 1e-13.
  double lo = 0.0, hi = std::max(1.0, dof);
  while (ChiSquareCdf(hi, dof) < probability) hi *= 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-13 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (ChiSquareCdf(mid, dof) < probability ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

double ChiSquareInverseCdf(double probability, double dof) {
  CHECK(probability > 0.0 && probability < 1.0) << probability;
  CHECK(dof > 0.0) << dof;
  // The estimators ask for one quantile several times per estimate (a
  // bisection of ~45 CDFs each time): the last answer per thread is kept.
  thread_local double last_probability = -1.0, last_dof = -1.0, last_quantile = 0.0;
  if (probability == last_probability && dof == last_dof) return last_quantile;
  last_probability = probability;
  last_dof = dof;
  last_quantile = InverseCdfByBisection(probability, dof);
  return last_quantile;
}

double NoncentralChiSquareCdf(double x, double dof, double lambda) {
  CHECK(lambda >= 0.0 && dof > 0.0) << "lambda " << lambda << " dof " << dof;
  if (x <= 0.0) return 0.0;
  const double half = 0.5 * lambda;
  if (half == 0.0) return ChiSquareCdf(x, dof);
  // Sum from the Poisson mode both ways, so a large lambda neither
  // underflows e^-lambda/2 nor needs thousands of terms from j = 0.
  const int mode = static_cast<int>(std::floor(half));
  auto weight = [half](int j) {
    return std::exp(-half + j * std::log(half) - std::lgamma(j + 1.0));
  };
  double sum = 0.0;
  for (int j = mode; j < mode + kMaxTerms; ++j) {
    const double w = weight(j);
    sum += w * ChiSquareCdf(x, dof + 2.0 * j);
    if (j > half && w < 1e-17) break;
  }
  for (int j = mode - 1; j >= 0; --j) {
    const double w = weight(j);
    sum += w * ChiSquareCdf(x, dof + 2.0 * j);
    if (w < 1e-17) break;
  }
  return std::min(1.0, sum);
}

double ChiSquarePower(double dof, double lambda, double alpha) {
  CHECK(alpha > 0.0 && alpha < 1.0) << alpha;
  return 1.0 - NoncentralChiSquareCdf(ChiSquareInverseCdf(1.0 - alpha, dof), dof, lambda);
}

double BinomialSurvival(int k, int n, double p) {
  CHECK(n >= 0 && p >= 0.0 && p <= 1.0) << n << " " << p;
  if (k <= 0) return 1.0;
  if (k > n || p == 0.0) return 0.0;
  if (p == 1.0) return 1.0;
  // The term at i from logarithms; its neighbours by their ratio. Summed
  // from k away from the mean: the tail above it where k is above the mean,
  // else 1 - the head below it (a term that underflows there is of a sum
  // that does not count).
  const auto term_at = [&](int i) {
    return std::exp(std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) +
                    i * std::log(p) + (n - i) * std::log1p(-p));
  };
  const double odds = p / (1.0 - p);
  double sum = 0.0;
  if (k > n * p) {
    double term = term_at(k);
    for (int i = k; i <= n && term > 0.0; ++i) {
      sum += term;
      if (term < 1e-17 * sum) break;  // Past the mode they fall geometrically.
      term *= odds * (n - i) / (i + 1.0);
    }
    return std::min(1.0, sum);
  }
  double term = term_at(k - 1);
  for (int i = k - 1; i >= 0 && term > 0.0; --i) {
    sum += term;
    if (term < 1e-17 * sum) break;
    term *= i / (odds * (n - i + 1.0));
  }
  return std::max(0.0, 1.0 - sum);
}

}  // namespace beamcal
