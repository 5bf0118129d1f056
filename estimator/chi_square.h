// The chi-square distribution, central and non-central: the check's test
// (p-value of a shift) and its power (the check plan); and the binomial tail
// of the outlier count.
#ifndef BEAMCAL_ESTIMATOR_CHI_SQUARE_H_
#define BEAMCAL_ESTIMATOR_CHI_SQUARE_H_

namespace beamcal {

// Regularized lower incomplete gamma P(a, x) = gamma(a, x) / Gamma(a) and
// its complement Q = 1 - P, each computed directly (series for x < a + 1,
// Lentz's continued fraction otherwise; Numerical Recipes 6.2), so a tiny
// p-value keeps its relative precision. a > 0, x >= 0.
double RegularizedGammaP(double a, double x);
double RegularizedGammaQ(double a, double x);

// P(X <= x) and P(X > x) for X ~ chi-square with `dof` > 0 degrees of freedom.
double ChiSquareCdf(double x, double dof);
double ChiSquareSurvival(double x, double dof);

// The x with ChiSquareCdf(x, dof) = probability, 0 < probability < 1.
double ChiSquareInverseCdf(double probability, double dof);

// P(X <= x) for X ~ non-central chi-square with `dof` degrees of freedom and
// non-centrality `lambda` >= 0 (X = |z + mu|^2, z ~ N(0, I), lambda = |mu|^2):
// the Poisson(lambda / 2) mixture of central chi-squares with dof + 2j degrees.
double NoncentralChiSquareCdf(double x, double dof, double lambda);

// Power of the chi-square test at level alpha against non-centrality lambda:
// P(X > ChiSquareInverseCdf(1 - alpha, dof)) for the non-central X.
double ChiSquarePower(double dof, double lambda, double alpha);

// P(X >= k) for X ~ Binomial(n, p): how likely k or more of n independent
// tests at level p fail. Summed from k up in logarithms (no overflow at any
// n), stopping where the terms no longer count.
double BinomialSurvival(int k, int n, double p);

}  // namespace beamcal

#endif  // BEAMCAL_ESTIMATOR_CHI_SQUARE_H_
