// beamcal check's statistics on cases computed by hand, and exact recovery
// from noise-free checks.
#include "estimator/tool_check.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <random>

#include "estimator/chi_square.h"
#include "estimator/joint_estimator.h"
#include "motions/check_plan.h"
#include "sim/scenario.h"
#include "sim/synthetic.h"
#include "tests/check_util.h"

namespace beamcal {
namespace {

Session OneLocate(const Eigen::Vector3d& tcp_in_sensor, double sigma) {
  Session s;
  s.tools.push_back(Tool{"torch", 0.6, std::nullopt});
  s.sensor.sigma_tcp = sigma;
  Observation o;
  o.id = "check-0";
  o.tool = "torch";
  // Flange upright 60 mm below the sensor origin: the TCP at (0, 0, 40) in {S}.
  o.base_from_flange = Pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -60));
  o.tcp_in_sensor = tcp_in_sensor;
  s.observations.push_back(o);
  return s;
}

TEST(ToolCheckTest, OneLocateByHand) {
  // One locate m = R^T (t + d + f - p) with R = Exp(dtheta): linearized,
  // m = m0 + d + dt - dp + [u]x dtheta (u = the TCP in {S}), so the shift
  // estimate is d = m - m0 and its covariance
  //   sigma^2 I + sigma_t^2 I + sigma_p^2 I + sigma_r^2 (|u|^2 I - u u^T).
  const double sigma = 0.01, sigma_t = 0.02, sigma_p = 0.01, sigma_r = 1e-4;
  const Eigen::Vector3d m0(0, 0, 40), shift(0.05, -0.03, 0.04);
  const Eigen::Vector3d u = m0 + shift;
  const Eigen::Matrix3d expected_cov =
      (sigma * sigma + sigma_t * sigma_t + sigma_p * sigma_p) * Eigen::Matrix3d::Identity() +
      sigma_r * sigma_r * (u.squaredNorm() * Eigen::Matrix3d::Identity() - u * u.transpose());
  const StatusOr<ToolCheckReport> r =
      CheckTools(HandCalibration(sigma_r, sigma_p, sigma_t), OneLocate(u, sigma));
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->tools.size(), 1u);
  const ToolShiftResult& t = r->tools[0];
  EXPECT_LT((t.shift_mm - shift).norm(), 1e-9);
  EXPECT_LT((t.offset_now - Eigen::Vector3d(0.05, -0.03, 100.04)).norm(), 1e-9);
  EXPECT_LT((t.covariance - expected_cov).norm(), 1e-12);
  const double chi2 = shift.dot(expected_cov.inverse() * shift);  // About 8.19.
  EXPECT_NEAR(t.chi2, chi2, 1e-8);
  EXPECT_EQ(t.dof, 3);
  EXPECT_NEAR(t.p_value, ChiSquareSurvival(chi2, 3), 1e-10);
  // p = 0.042: not significant at 0.01, norm 0.071 mm within 0.2 mm.
  EXPECT_EQ(t.verdict, "unchanged");
  EXPECT_EQ(r->verdict, "ok");
  // One orientation: the sensor is not tested.
  EXPECT_FALSE(r->sensor.tested);
  EXPECT_EQ(r->sensor.verdict, "not-tested");
  EXPECT_FALSE(r->sensor.shift_p_mm.has_value());
  EXPECT_EQ(r->sensor.dof, 0);

  ToolCheckOptions loose;
  loose.alpha = 0.05;
  EXPECT_EQ(CheckTools(HandCalibration(sigma_r, sigma_p, sigma_t), OneLocate(u, sigma), loose)
                ->tools[0]
                .verdict,
            "changed");
  ToolCheckOptions tight;
  tight.tolerance_mm = 0.05;
  const StatusOr<ToolCheckReport> out =
      CheckTools(HandCalibration(sigma_r, sigma_p, sigma_t), OneLocate(u, sigma), tight);
  EXPECT_EQ(out->tools[0].verdict, "out-of-tolerance");
  EXPECT_EQ(out->verdict, "out-of-tolerance");
  EXPECT_NE(out->advice.find("mostly along +x of the flange"), std::string::npos) << out->advice;
}

class ToolCheckSimulatedTest : public ::testing::Test {
 protected:
  void SetUp() override {
    truth_ = PaperScenario();
    std::mt19937_64 rng(3);
    GeneralMotionOptions g;
    g.sigma = Eigen::Vector3d::Constant(0.01);
    // The calibration's values are put at the truth (its covariance stays the
    // noisy session's), so that noise-free checks are fitted exactly.
    JointEstimatorOptions options;
    options.loss = LossType::kNone;
    StatusOr<CalibrationResult> r = EstimateJoint(MakeGeneralSession(truth_, g, &rng), options);
    ASSERT_TRUE(r.ok()) << r.status().message();
    calibration_ = *r;
    calibration_.base_from_sensor = truth_.base_from_sensor;
    calibration_.tools[0].offset = truth_.tools[0].tcp_in_flange;
    CheckPlanOptions plan_options;
    plan_options.sigma_tcp = Eigen::Vector3d::Constant(0.01);
    StatusOr<CheckPlan> plan = PlanCheck(calibration_, plan_options);
    ASSERT_TRUE(plan.ok());
    targets_ = plan->targets;
  }

  // Noise-free located TCPs of the targets on the cell now: the tool moved
  // by tool_shift (in {F}), the sensor by sensor_shift and turned by
  // sensor_rotation (a rotation vector in {B}, rad) about its origin.
  Session Check(const Eigen::Vector3d& tool_shift, const Eigen::Vector3d& sensor_shift, int count,
                const Eigen::Vector3d& sensor_rotation = Eigen::Vector3d::Zero()) const {
    Scenario now = truth_;
    now.tools[0].tcp_in_flange += tool_shift;
    now.base_from_sensor.translation += sensor_shift;
    now.base_from_sensor.rotation =
        Eigen::Quaterniond(ExpSO3(sensor_rotation) * truth_.base_from_sensor.RotationMatrix());
    Session s = now.SessionSkeleton();
    s.sensor.sigma_tcp = 0.01;
    std::mt19937_64 rng(1);  // Draws multiplied by sigma 0.
    for (int i = 0; i < count; ++i)
      s.observations.push_back(PointObservation(now, targets_[i].base_from_flange,
                                                targets_[i].stage, Eigen::Vector3d::Zero(), &rng));
    return s;
  }

  Scenario truth_;
  CalibrationResult calibration_;
  std::vector<CheckTarget> targets_;
};

TEST_F(ToolCheckSimulatedTest, NoiseFreeToolShiftIsRecoveredExactly) {
  ASSERT_GE(targets_.size(), 3u);
  const Eigen::Vector3d shift(0.3, -0.1, 0.2);
  const StatusOr<ToolCheckReport> r =
      CheckTools(calibration_, Check(shift, Eigen::Vector3d::Zero(), 3));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_LT((r->tools[0].shift_mm - shift).norm(), 1e-7);
  EXPECT_EQ(r->tools[0].verdict, "out-of-tolerance");
  EXPECT_TRUE(r->sensor.tested);
  EXPECT_EQ(r->sensor.dof, 3);  // Three orientations, one sensor point: position only.
  EXPECT_FALSE(r->sensor.shift_rot_deg.has_value());
  EXPECT_LT(r->sensor.chi2, 1e-8);
  EXPECT_EQ(r->sensor.verdict, "unchanged");
  EXPECT_EQ(r->verdict, "out-of-tolerance");
  // --update: the new offset, the sensor as stored.
  EXPECT_LT((r->updated.tools[0].offset - (truth_.tools[0].tcp_in_flange + shift)).norm(), 1e-7);
  EXPECT_EQ(r->updated.base_from_sensor.translation, calibration_.base_from_sensor.translation);
}

TEST_F(ToolCheckSimulatedTest, NoiseFreeSensorShiftIsTheSensors) {
  const Eigen::Vector3d shift(0.0, 0.3, -0.1);
  const StatusOr<ToolCheckReport> r =
      CheckTools(calibration_, Check(Eigen::Vector3d::Zero(), shift, 3));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->sensor.verdict, "moved");
  ASSERT_TRUE(r->sensor.shift_p_mm.has_value());
  EXPECT_LT((*r->sensor.shift_p_mm - shift).norm(), 1e-7);
  EXPECT_LT(r->tools[0].shift_mm.norm(), 1e-7);
  EXPECT_EQ(r->verdict, "sensor-moved");
  EXPECT_NE(r->advice.find("the sensor moved"), std::string::npos);
  EXPECT_LT((r->updated.base_from_sensor.translation - truth_.base_from_sensor.translation - shift)
                .norm(),
            1e-7);
  // With one orientation the same sensor shift is the tool's.
  const StatusOr<ToolCheckReport> one =
      CheckTools(calibration_, Check(Eigen::Vector3d::Zero(), shift, 1));
  ASSERT_TRUE(one.ok());
  EXPECT_EQ(one->sensor.verdict, "not-tested");
  EXPECT_NEAR(one->tools[0].shift_mm.norm(), shift.norm(), 1e-7);
}

// Where every TCP sits at one point u of the sensor (the default plan: three
// orientations, no spread), a sensor rotation w about the sensor origin
// moves every located TCP by the same amount: m = R0^T Exp(-w) R0 u. The
// check's position shift s explains it exactly, m = u - R0^T s, with
// s = (I - Exp(-w)) u_B (u_B = R0 u), and the tools by no shift: the
// rotation is not separable from a translation there, only the displacement
// of the point u is. So the sensor is tested in position only (no
// shift_rot_deg), a rotation shows as the sensor having moved by s (not as a
// tool shift), a rotation about u_B itself moves nothing, and --update's
// sensor is right at u, where the checks locate.
TEST_F(ToolCheckSimulatedTest, NoiseFreeSensorRotationWithoutSpreadIsTheSensorsShiftAtTheTcp) {
  ASSERT_GE(targets_.size(), 3u);
  for (size_t i = 1; i < 3; ++i)  // The premise: no spread.
    ASSERT_LT((targets_[i].tcp_in_sensor - targets_[0].tcp_in_sensor).norm(), 1e-12);
  const Eigen::Matrix3d r0 = truth_.base_from_sensor.RotationMatrix();
  const Eigen::Vector3d u_in_base = r0 * targets_[0].tcp_in_sensor;
  // 0.3 deg about an axis normal to u_B: about 0.2 mm at the 40 mm lever.
  const Eigen::Vector3d w = 0.3 * kDegToRad * u_in_base.unitOrthogonal();
  const StatusOr<ToolCheckReport> r =
      CheckTools(calibration_, Check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 3, w));
  ASSERT_TRUE(r.ok()) << r.status().message();
  const Eigen::Vector3d s = (Eigen::Matrix3d::Identity() - ExpSO3(-w)) * u_in_base;
  EXPECT_GT(s.norm(), 0.2);
  EXPECT_EQ(r->sensor.dof, 3);
  EXPECT_FALSE(r->sensor.shift_rot_deg.has_value());
  ASSERT_TRUE(r->sensor.shift_p_mm.has_value());
  EXPECT_LT((*r->sensor.shift_p_mm - s).norm(), 1e-7);
  EXPECT_EQ(r->sensor.verdict, "moved");
  EXPECT_EQ(r->verdict, "sensor-moved");
  EXPECT_LT(r->tools[0].shift_mm.norm(), 1e-7);
  // The rotation as stored (to rounding: Exp(0) times it).
  EXPECT_LT(RotationErrorDeg(r->updated.base_from_sensor.rotation,
                             calibration_.base_from_sensor.rotation),
            1e-9);
  const Session check = Check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 3, w);
  for (const Observation& o : check.observations) {
    const Eigen::Vector3d predicted =
        r->updated.base_from_sensor.Inverse() * (o.base_from_flange * r->updated.tools[0].offset);
    EXPECT_LT((predicted - *o.tcp_in_sensor).norm(), 1e-7) << o.id;
  }

  // About u_B itself: no located TCP moves, nothing to see.
  const Eigen::Vector3d about_u = 0.3 * kDegToRad * u_in_base.normalized();
  const StatusOr<ToolCheckReport> none =
      CheckTools(calibration_, Check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 3, about_u));
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->sensor.verdict, "unchanged");
  EXPECT_LT(none->sensor.chi2, 1e-8);
  EXPECT_LT(none->tools[0].shift_mm.norm(), 1e-7);
}

// Spread over the sensor (the candidates' TCPs 10 mm about the centre, the
// tool turned and tilted), the rotation's columns [u]x differ from locate to
// locate and separate from the position's: the check tests all six sensor
// directions and recovers a pure rotation exactly, with no position shift
// and no tool shift.
TEST_F(ToolCheckSimulatedTest, NoiseFreeSensorRotationWithSpreadIsRecoveredExactly) {
  CheckPlanOptions plan_options;
  targets_ = CheckCandidates(calibration_, calibration_.tools[0].offset, plan_options, 8);
  const Eigen::Vector3d w = 0.3 * kDegToRad * Eigen::Vector3d(1.0, -2.0, 0.5).normalized();
  const StatusOr<ToolCheckReport> r =
      CheckTools(calibration_, Check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 8, w));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->sensor.dof, 6);
  ASSERT_TRUE(r->sensor.shift_rot_deg.has_value());
  ASSERT_TRUE(r->sensor.shift_p_mm.has_value());
  // The estimate's rotation vector composes on the left as the truth's does.
  EXPECT_LT((*r->sensor.shift_rot_deg - w * kRadToDeg).norm(), 1e-6);
  EXPECT_LT(r->sensor.shift_p_mm->norm(), 1e-6);
  EXPECT_EQ(r->sensor.verdict, "moved");
  EXPECT_LT(r->tools[0].shift_mm.norm(), 1e-6);
  EXPECT_LT(
      RotationErrorDeg(r->updated.base_from_sensor.rotation,
                       Eigen::Quaterniond(ExpSO3(w) * truth_.base_from_sensor.RotationMatrix())),
      1e-6);
}

TEST_F(ToolCheckSimulatedTest, PredictionIsTheCheckAtZeroShift) {
  StatusOr<ToolCheckPrediction> p =
      PredictToolCheck(calibration_, Check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 3),
                       Eigen::Vector3d::Constant(0.01));
  ASSERT_TRUE(p.ok());
  const StatusOr<ToolCheckReport> r =
      CheckTools(calibration_, Check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 3));
  EXPECT_LT((p->shift_covariance[0] - r->tools[0].covariance).norm(),
            1e-9 * r->tools[0].covariance.norm());
  EXPECT_EQ(p->sensor_rank, 3);
  // Power against the shift's own non-centrality.
  const Eigen::Vector3d d(0.02, 0, 0);
  EXPECT_NEAR(p->Power(0, d, 0.01),
              ChiSquarePower(3, d.dot(p->shift_covariance[0].inverse() * d), 0.01), 1e-12);
}

// A declared exact robot (0, at the top or per observation) is today's
// check bit for bit; robot pose noise is modelled: the tool shift from
// noise-free locates is still exact, its covariance wider.
TEST_F(ToolCheckSimulatedTest, ExactRobotIsTodaysCheckAndRobotNoiseWidensIt) {
  const Eigen::Vector3d shift(0.3, -0.1, 0.2);
  Session s = Check(shift, Eigen::Vector3d::Zero(), 3);
  const StatusOr<ToolCheckReport> today = CheckTools(calibration_, s);
  ASSERT_TRUE(today.ok()) << today.status().message();
  s.robot = RobotNoise{0.0, 0.0};
  s.observations[1].robot = RobotNoise{0.0, 0.0};
  const StatusOr<ToolCheckReport> exact = CheckTools(calibration_, s);
  ASSERT_TRUE(exact.ok()) << exact.status().message();
  EXPECT_EQ(exact->tools[0].shift_mm, today->tools[0].shift_mm);
  EXPECT_EQ(exact->tools[0].covariance, today->tools[0].covariance);
  EXPECT_EQ(exact->tools[0].chi2, today->tools[0].chi2);
  EXPECT_EQ(exact->tools[0].p_value, today->tools[0].p_value);
  EXPECT_EQ(exact->sensor.chi2, today->sensor.chi2);
  EXPECT_EQ(exact->verdict, today->verdict);
  EXPECT_EQ(exact->updated.covariance, today->updated.covariance);

  s.robot = RobotNoise{0.02, 0.005};
  s.observations[1].robot.reset();
  const StatusOr<ToolCheckReport> noisy = CheckTools(calibration_, s);
  ASSERT_TRUE(noisy.ok()) << noisy.status().message();
  EXPECT_LT((noisy->tools[0].shift_mm - shift).norm(), 1e-7);
  EXPECT_EQ(noisy->sensor.dof, today->sensor.dof);  // The tested directions are the poses'.
  // The robot adds 0.02^2 mm^2 per axis at least to each locate's variance:
  // every direction of the shift's covariance widens.
  const Eigen::Matrix3d wider = noisy->tools[0].covariance - today->tools[0].covariance;
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(wider).eigenvalues().minCoeff(), 0.0);
  EXPECT_LT(noisy->tools[0].chi2, today->tools[0].chi2);
}

TEST_F(ToolCheckSimulatedTest, BadInputIsNamed) {
  Session s = Check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 1);
  s.observations[0].tool = "gripper";
  StatusOr<ToolCheckReport> r = CheckTools(calibration_, s);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidInput);
  EXPECT_NE(r.status().message().find("observations[0] (id \"check-0\"): tool: \"gripper\""),
            std::string::npos)
      << r.status().message();

  CalibrationResult partial = calibration_;
  partial.determined[2] = false;
  r = CheckTools(partial, Check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 1));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnobservable);
  EXPECT_NE(r.status().message().find("rot_z"), std::string::npos);
  partial = calibration_;
  partial.determined[7] = false;  // torch.y.
  r = CheckTools(partial, Check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 1));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnobservable);
  EXPECT_NE(r.status().message().find("tool \"torch\""), std::string::npos) << r.status().message();

  s = Check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 1);
  s.sensor.sigma_tcp.reset();
  calibration_.residuals = ResidualSummary();
  r = CheckTools(calibration_, s);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("sensor.sigma_tcp"), std::string::npos);
}

}  // namespace
}  // namespace beamcal
