// Helpers shared by the tests: random poses, matchers that explain failures.
#ifndef BEAMCAL_TESTS_TEST_UTIL_H_
#define BEAMCAL_TESTS_TEST_UTIL_H_

#include <cstdlib>
#include <random>
#include <string>

#include <gmock/gmock.h>

#include "core/geometry.h"

namespace beamcal {

// Uniform random rotation (Shoemake).
template <typename Rng>
Eigen::Quaterniond RandomRotation(Rng* rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double u1 = u(*rng), u2 = u(*rng) * 2 * kPi, u3 = u(*rng) * 2 * kPi;
  return Eigen::Quaterniond(std::sqrt(u1) * std::cos(u3), std::sqrt(1 - u1) * std::sin(u2),
                            std::sqrt(1 - u1) * std::cos(u2), std::sqrt(u1) * std::sin(u3))
      .normalized();
}

// PoseNear(expected, rot_tol_deg, trans_tol_mm): rotation and translation
// within the tolerances; the failure message gives both errors.
MATCHER_P3(PoseNear, expected, rot_tol_deg, trans_tol_mm, "") {
  const double rot = RotationErrorDeg(arg.rotation, expected.rotation);
  const double trans = (arg.translation - expected.translation).norm();
  *result_listener << "rotation error " << rot << " deg, translation error " << trans << " mm";
  return rot <= rot_tol_deg && trans <= trans_tol_mm;
}

// VectorNear(expected, tol): max-norm of the difference within tol.
MATCHER_P2(VectorNear, expected, tol, "") {
  const double err = (arg - expected).cwiseAbs().maxCoeff();
  *result_listener << "max abs difference " << err << " (got " << arg.transpose() << ")";
  return err <= tol;
}

inline std::string TestDataDir() {
  const char* dir = std::getenv("BEAMCAL_TEST_DATA");
  return dir ? dir : "tests/data";
}

}  // namespace beamcal

#endif  // BEAMCAL_TESTS_TEST_UTIL_H_
