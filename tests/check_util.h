// The stored calibrations of the check's tests: the paper cell calibrated
// with the minimal plan (seed 3) and estimated, once per suite, in a
// temporary folder (cal_session.json, cal.json), for the end-to-end tests;
// a calibration by hand; and the paper cell calibrated from general
// motions, for the Monte Carlo tests.
#ifndef BEAMCAL_TESTS_CHECK_UTIL_H_
#define BEAMCAL_TESTS_CHECK_UTIL_H_

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <filesystem>
#include <random>
#include <string>

#include "estimator/joint_estimator.h"
#include "sim/scenario.h"
#include "sim/synthetic.h"
#include "tests/test_util.h"

namespace beamcal {

// The sensor at the base origin, one tool t = (0, 0, 100) mm; diagonal
// covariance: rotation sigma_r (rad), position sigma_p, tool sigma_t (mm).
inline CalibrationResult HandCalibration(double sigma_r, double sigma_p, double sigma_t) {
  CalibrationResult c;
  c.method = "joint";
  c.base_from_sensor = Pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero());
  ToolResult tool;
  tool.name = "torch";
  tool.offset = Eigen::Vector3d(0, 0, 100);
  c.tools.push_back(tool);
  c.covariance_labels = {"rot_x", "rot_y",   "rot_z",   "p_x",    "p_y",
                         "p_z",   "torch.x", "torch.y", "torch.z"};
  Eigen::VectorXd variance(9);
  variance << Eigen::Vector3d::Constant(sigma_r * sigma_r),
      Eigen::Vector3d::Constant(sigma_p * sigma_p), Eigen::Vector3d::Constant(sigma_t * sigma_t);
  c.covariance = variance.asDiagonal();
  c.determined.assign(9, true);
  c.rank = 9;
  return c;
}

// The paper cell and its calibration from 12 general motions located at
// `sigma` mm per coordinate, the robot reaching each pose to `robot` (0: an
// exact robot, no draws) and the session declaring it; joint, no loss.
struct CalibratedCell {
  Scenario truth;
  CalibrationResult calibration;
};
inline CalibratedCell CalibratePaperCell(double sigma, const RobotNoise& robot,
                                         std::mt19937_64* rng) {
  CalibratedCell c;
  c.truth = PaperScenario();
  GeneralMotionOptions g;
  g.sigma = Eigen::Vector3d::Constant(sigma);
  g.robot = robot;
  const Session session = MakeGeneralSession(c.truth, g, rng);
  JointEstimatorOptions options;
  options.loss = LossType::kNone;
  StatusOr<CalibrationResult> r = EstimateJoint(session, options);
  CHECK(r.ok()) << r.status().message();
  c.calibration = *r;
  return c;
}

class CalibratedCellTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(MakeTempDir());
    ASSERT_EQ(RunBeamcal("simulate --scenario=paper --plan=minimal --seed=3 --out=" +
                         Path("cal_session.json"))
                  .exit_code,
              0);
    ASSERT_EQ(
        RunBeamcal("estimate --session=" + Path("cal_session.json") + " --out=" + Path("cal.json"))
            .exit_code,
        0);
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Path(const std::string& name) { return *dir_ + "/" + name; }

 private:
  static inline std::string* dir_ = nullptr;
};

}  // namespace beamcal

#endif  // BEAMCAL_TESTS_CHECK_UTIL_H_
