// Degenerate data and failed solves: the estimator converges to the right
// answer or says it failed (exit 3 unobservable, 4 not converged), and
// never reports NaN or a number it cannot back.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <optional>
#include <random>
#include <regex>
#include <string>

#include "bench/monte_carlo.h"
#include "bench/simulation.h"
#include "core/session_io.h"
#include "estimator/covariance.h"
#include "estimator/estimate.h"
#include "estimator/joint_estimator.h"
#include "sim/scenario.h"
#include "tests/synthetic.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

namespace fs = std::filesystem;

// Two solves of the same data that both converge find the same minimum up to
// the solver's tolerances (relative 1e-12 on cost and parameters, about
// 1e-9 mm on lengths of 1000 mm); 1e-5 mm is far above that and far below
// the noise (0.01 mm per point). A different answer is a different local
// minimum, which must have been refused.
constexpr double kSameMinimumMm = 1e-5;
constexpr double kSameMinimumDeg = 1e-6;

// A NaN or infinity printed as a word ("provenance" holds "nan" inside one).
bool HasNonFinite(const std::string& text) {
  static const std::regex kNonFinite("\\b(nan|NaN|inf|Inf|infinity|Infinity)\\b");
  return std::regex_search(text, kNonFinite);
}

// Writes `session` to dir/name.json and returns the path.
std::string Write(const Session& session, const std::string& dir, const std::string& name) {
  const std::string path = dir + "/" + name + ".json";
  const Status written = WriteSessionFile(session, path);
  EXPECT_TRUE(written.ok()) << written.message();
  return path;
}

class DegenerateCliTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = MakeTempDir(); }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs estimate on `path` with --out; checks the common contract: the exit
  // code, nothing written unless it succeeded, no NaN anywhere.
  CommandOutput Estimate(const std::string& path, const std::string& extra, int expected_exit) {
    const std::string out = dir_ + "/result.json";
    fs::remove(out);
    const CommandOutput r =
        RunBeamcal("estimate --session=" + path + " --out=" + out + " " + extra);
    EXPECT_EQ(r.exit_code, expected_exit) << r.err;
    EXPECT_EQ(fs::exists(out), expected_exit == 0) << "--out written by a failed estimate";
    EXPECT_FALSE(HasNonFinite(r.out)) << r.out;
    EXPECT_FALSE(HasNonFinite(r.err)) << r.err;
    if (fs::exists(out)) {
      EXPECT_FALSE(HasNonFinite(ReadAll(out)));
    }
    return r;
  }

  std::string dir_;
};

// Pure translations: the tool offset and the sensor position trade off
// (3 null directions). Exit 3 naming the remedy; --allow-partial writes the
// determined rotation with nulls for the rest.
TEST_F(DegenerateCliTest, TranslationsOnlyExit3AndAllowPartialWritesNulls) {
  std::mt19937_64 rng(11);
  const Scenario s = PaperScenario();
  GeneralMotionOptions g;
  g.max_rotation_deg = 0.0;
  const std::string path = Write(MakeGeneralSession(s, g, &rng), dir_, "translations");
  for (const char* method : {"joint", "linear"}) {
    const CommandOutput r = Estimate(path, std::string("--method=") + method, 3);
    EXPECT_NE(r.err.find("cannot be separated"), std::string::npos) << method << ": " << r.err;
    EXPECT_NE(r.err.find("add rotations about two non-parallel axes"), std::string::npos) << r.err;
  }
  Estimate(path, "--allow-partial", 0);
  const StatusOr<CalibrationResult> result = ReadResultFile(dir_ + "/result.json");
  ASSERT_TRUE(result.ok()) << result.status().message();
  EXPECT_EQ(result->rank, 6);
  EXPECT_FALSE(result->unobservable.empty());
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(result->sensor_rot_sigma_deg[i].has_value())
        << "the rotation is determined by translations";
    EXPECT_FALSE(result->tools[0].sigma[i].has_value())
        << "an undetermined offset must have a null sigma";
  }
}

// Translations and rotations, but the noise level in the session is ten
// times too small: every point is 10 sigma off, the answer does not fit the
// data, and the estimate is refused (exit 4) rather than reported.
TEST_F(DegenerateCliTest, WrongNoiseLevelIsRefusedWithExit4) {
  std::mt19937_64 rng(12);
  const Scenario s = PaperScenario();
  GeneralMotionOptions g;
  g.poses = 20;
  Session session = MakeGeneralSession(s, g, &rng);
  session.sensor.sigma_tcp_xyz = Eigen::Vector3d::Constant(0.001);
  const CommandOutput r = Estimate(Write(session, dir_, "wrong_sigma"), "", 4);
  EXPECT_NE(r.err.find("do not fit the model"), std::string::npos) << r.err;
}

// A tool whose offset changed half-way (a collision): half the points do not
// fit any one offset; refused (exit 4), not averaged.
TEST_F(DegenerateCliTest, ToolThatChangedHalfWayIsRefusedWithExit4) {
  std::mt19937_64 rng(13);
  Scenario s = PaperScenario();
  GeneralMotionOptions g;
  g.poses = 20;
  Session session = MakeGeneralSession(s, g, &rng);
  s.tools[0].tcp_in_flange += Eigen::Vector3d(1.0, -0.5, 0.8);
  for (size_t i = session.observations.size() / 2; i < session.observations.size(); ++i) {
    Observation& o = session.observations[i];
    o = PointObservation(s, o.base_from_flange, o.id, Eigen::Vector3d::Constant(0.01), &rng);
  }
  const CommandOutput r = Estimate(Write(session, dir_, "bent_tool"), "", 4);
  EXPECT_NE(r.err.find("observations do not fit the model"), std::string::npos) << r.err;
}

// Too few points for any initial estimate: exit 3 with both initializers'
// reasons, for every method.
TEST_F(DegenerateCliTest, TwoPointsGiveNoInitialEstimate) {
  std::mt19937_64 rng(14);
  GeneralMotionOptions g;
  g.poses = 2;
  const std::string path = Write(MakeGeneralSession(PaperScenario(), g, &rng), dir_, "two_points");
  const CommandOutput joint = Estimate(path, "", 3);
  EXPECT_NE(joint.err.find("the closed form failed"), std::string::npos) << joint.err;
  EXPECT_NE(joint.err.find("at least 3 located TCPs"), std::string::npos) << joint.err;
  for (const char* method : {"joint-edges", "closed-form", "closed-form-hyper", "linear"})
    Estimate(path, std::string("--method=") + method, 3);
}

// `p` turned by angle_deg about a random axis, its sensor position and tool
// offset moved by sensor_mm and tool_mm in random directions.
CalibrationParameters Perturbed(CalibrationParameters p, double angle_deg, double sensor_mm,
                                double tool_mm, std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  auto direction = [&] {
    return Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng)).normalized();
  };
  p.base_from_sensor.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(angle_deg * kDegToRad, direction())) *
      p.base_from_sensor.rotation;
  p.base_from_sensor.translation += sensor_mm * direction();
  p.tcp_in_flange[0] += tool_mm * direction();
  return p;
}

// The joint estimate from `start`, or nullopt when it was refused (which
// must be as not converged: the data are fine, only the start is bad).
std::optional<CalibrationResult> EstimateFrom(const Session& session,
                                              const CalibrationParameters& start) {
  JointEstimatorOptions options;
  options.initialization = Initialization::kGiven;
  options.initial = start;
  StatusOr<CalibrationResult> r = EstimateJoint(session, options);
  if (r.ok()) return std::move(*r);
  EXPECT_EQ(r.status().code(), StatusCode::kNotConverged) << r.status().message();
  return std::nullopt;
}

// A noise-free session and starts far from the truth (given, as if both
// initializers were off): from each start the estimate is exact or refused.
TEST(DegenerateTest, BadStartsConvergeExactlyOrAreRefused) {
  std::mt19937_64 rng(21);
  const Scenario s = RandomScenario(&rng);
  GeneralMotionOptions g;
  g.sigma = Eigen::Vector3d::Zero();
  g.write_sigma = false;
  Session session = MakeGeneralSession(s, g, &rng);
  session.sensor.sigma_tcp = 0.01;
  int converged = 0, refused = 0;
  for (const double angle_deg : {5.0, 20.0, 45.0, 90.0, 135.0, 179.0}) {
    for (const double offset_mm : {10.0, 100.0, 500.0}) {
      const std::optional<CalibrationResult> r = EstimateFrom(
          session, Perturbed(TruthParameters(s), angle_deg, offset_mm, offset_mm, &rng));
      if (!r) {
        ++refused;
        continue;
      }
      ++converged;
      EXPECT_THAT(r->base_from_sensor,
                  PoseNear(s.base_from_sensor, kSameMinimumDeg, kSameMinimumMm))
          << "start " << angle_deg << " deg, " << offset_mm << " mm";
      EXPECT_THAT(r->tools[0].offset, VectorNear(s.tools[0].tcp_in_flange, kSameMinimumMm))
          << "start " << angle_deg << " deg, " << offset_mm << " mm";
    }
  }
  std::printf("bad starts: %d converged to the truth, %d refused\n", converged, refused);
  // The near starts are inside the basin of convergence.
  EXPECT_GE(converged, 3);
}

// The same with noise: a converged answer from a bad start equals the one
// from the initializers (same data, same minimum).
TEST(DegenerateTest, BadStartsWithNoiseFindTheSameMinimumOrAreRefused) {
  std::mt19937_64 rng(22);
  const Scenario s = RandomScenario(&rng);
  const Session session = MakeGeneralSession(s, GeneralMotionOptions(), &rng);
  const StatusOr<CalibrationResult> reference = EstimateJoint(session, JointEstimatorOptions());
  ASSERT_TRUE(reference.ok()) << reference.status().message();
  int converged = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const std::optional<CalibrationResult> r =
        EstimateFrom(session, Perturbed(TruthParameters(s), 15.0 * trial, 0.0, 20.0 * trial, &rng));
    if (!r) continue;
    ++converged;
    EXPECT_THAT(r->base_from_sensor,
                PoseNear(reference->base_from_sensor, kSameMinimumDeg, kSameMinimumMm))
        << "trial " << trial;
    EXPECT_THAT(r->tools[0].offset, VectorNear(reference->tools[0].offset, kSameMinimumMm))
        << "trial " << trial;
  }
  EXPECT_GE(converged, 1);
}

// Too few iterations to converge from a far start: refused, not reported.
TEST(DegenerateTest, IterationLimitIsNotConverged) {
  std::mt19937_64 rng(23);
  const Scenario s = RandomScenario(&rng);
  const Session session = MakeGeneralSession(s, GeneralMotionOptions(), &rng);
  CalibrationParameters start = TruthParameters(s);
  start.base_from_sensor.translation += Eigen::Vector3d(50, -40, 30);
  start.tcp_in_flange[0] += Eigen::Vector3d(-30, 20, 40);
  for (const LossType loss : {LossType::kNone, LossType::kHuber}) {
    JointEstimatorOptions options;
    options.initialization = Initialization::kGiven;
    options.initial = start;
    options.loss = loss;
    options.solver.max_num_iterations = 1;
    const StatusOr<CalibrationResult> r = EstimateJoint(session, options);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), StatusCode::kNotConverged) << r.status().message();
  }
}

// The minimal plan simulated on the random cell of `seed`.
StatusOr<SimulationRun> MinimalPlanRun(uint64_t seed) {
  SimulationOptions o;
  o.scenario = "random";
  o.seed = seed;
  o.procedure.plan = PlanKind::kMinimal;
  return Simulate(o);
}

// |dt|^2 / trace(CRLB_t) of the session's first tool, the bound for the
// measurements of `po` at the truth.
double ToolErrorOverBound(const Session& session, const CalibrationResult& r,
                          const ProblemOptions& po) {
  const StatusOr<CramerRaoBound> bound = ComputeCramerRaoBound(session, TruthOf(session), po);
  EXPECT_TRUE(bound.ok()) << bound.status().message();
  if (!bound.ok()) return std::numeric_limits<double>::infinity();
  return r.truth_error->tool_offset_mm[0].second.squaredNorm() /
         bound->ToolCovariance(session.tools[0].name).trace();
}

// Minimal plans on random cells leave the algebraic initializers poorly
// conditioned (with 8 located TCPs the linear estimate can be degrees off);
// the joint estimate is still right or refused. Right: |dt|^2 within 26.6
// traces of the bound (a 1-dof chi-square at 1 - 1e-6, the worst case of an
// efficient estimate).
TEST(DegenerateTest, PoorlyConditionedInitializersStillGiveTheRightAnswerOrNone) {
  double worst_linear_deg = 0.0;
  int answered = 0;
  for (uint64_t seed = 1; seed <= 16; ++seed) {
    const StatusOr<SimulationRun> run = MinimalPlanRun(seed);
    ASSERT_TRUE(run.ok()) << run.status().message();
    if (!run->procedure.status.ok()) continue;
    const Session& session = run->trial.session;
    EstimateOptions linear;
    linear.method = Method::kLinear;
    const StatusOr<CalibrationResult> l = beamcal::Estimate(session, linear);
    if (l.ok()) worst_linear_deg = std::max(worst_linear_deg, l->truth_error->sensor_rot_deg);

    const StatusOr<CalibrationResult> r = beamcal::Estimate(session, EstimateOptions());
    if (!r.ok()) {
      EXPECT_TRUE(r.status().code() == StatusCode::kNotConverged ||
                  r.status().code() == StatusCode::kUnobservable)
          << r.status().message();
      continue;
    }
    ++answered;
    ProblemOptions po;
    po.sigma_tcp = *session.sensor.TcpSigma();
    EXPECT_LE(ToolErrorOverBound(session, *r, po), 26.6) << "seed " << seed;
  }
  std::printf("minimal plans: %d answered; worst linear initial rotation error %.3f deg\n",
              answered, worst_linear_deg);
  EXPECT_GE(answered, 12);
}

// The edge residual (a distance to a line) folds: from the linear start of
// these minimal plans (up to 14 deg off) the edge fit alone settled in a
// wrong minimum and refused ("8 of 8 observations do not fit the model").
// They were the bench's random-minimal trials 136, 184 and 340 (seed 1):
// about 3 in 1000 start more than 5 deg off. Which trials those are depends
// on the compiler's arithmetic (clang's start 3.0 and 4.7 deg off on two of
// them), so the test takes the first three trials that start that far off,
// whichever they are; a fit on the located points first must bring them to
// the truth (the gate as above, with the bound of the edges).
TEST(DegenerateTest, EdgeFitFromAFarLinearStartFindsTheRightMinimum) {
  constexpr int kFarStarts = 3;
  constexpr int kMostTrials = 2000;
  int far = 0, trial = 0;
  for (; trial < kMostTrials && far < kFarStarts; ++trial) {
    const uint64_t seed = TrialSeed(1, "random-minimal", trial);
    const StatusOr<SimulationRun> run = MinimalPlanRun(seed);
    ASSERT_TRUE(run.ok()) << run.status().message();
    if (!run->procedure.status.ok()) continue;
    const Session& session = run->trial.session;
    // The linear start itself (the linear method refuses it as an answer:
    // its residuals are hundreds of sigmas, issue 12).
    JointEstimatorOptions linear;
    linear.initialization = Initialization::kLinear;
    std::string how;
    const StatusOr<CalibrationParameters> l = InitialEstimate(session, linear, &how);
    if (!l.ok() || RotationErrorDeg(l->base_from_sensor.rotation,
                                    session.truth->base_from_sensor.rotation) <= 5.0)
      continue;
    ++far;
    EstimateOptions edges;
    edges.method = Method::kJointEdges;
    const StatusOr<CalibrationResult> r = beamcal::Estimate(session, edges);
    ASSERT_TRUE(r.ok()) << "trial " << trial << ": " << r.status().message();
    ProblemOptions po;
    po.measurements = MeasurementKind::kEdges;
    po.sigma_edge = *session.sensor.sigma_edge;
    EXPECT_LE(ToolErrorOverBound(session, *r, po), 26.6) << "trial " << trial;
  }
  std::printf("%d far linear starts in the first %d random-minimal trials\n", far, trial);
  EXPECT_EQ(far, kFarStarts) << "the linear start is no longer far in " << kMostTrials << " trials";
}

// Numbers that overflow the arithmetic (the reader refuses them; a session
// built in code can hold them): every method fails cleanly, none answers.
// A huge located TCP alone used to abort the linear method on a CHECK in
// CalibrationProblem::Information(); a huge flange position, the motion
// analysis' hash grids.
TEST(DegenerateTest, EveryMethodRefusesNumbersThatOverflow) {
  std::mt19937_64 rng(24);
  const Scenario s = PaperScenario();
  const Session clean = MakeGeneralSession(s, GeneralMotionOptions(), &rng);
  Session huge_point = clean;
  *huge_point.observations[5].tcp_in_sensor = Eigen::Vector3d(-1e300, 1e300, 1e300);
  Session huge_flange = huge_point;
  huge_flange.observations[3].base_from_flange.translation.x() = 1e300;
  for (const Session* session : {&huge_point, &huge_flange}) {
    for (const Method method : {Method::kJoint, Method::kJointEdges, Method::kClosedForm,
                                Method::kClosedFormHyper, Method::kLinear}) {
      EstimateOptions options;
      options.method = method;
      const StatusOr<CalibrationResult> r = beamcal::Estimate(*session, options);
      EXPECT_FALSE(r.ok()) << MethodName(method) << " answered";
    }
  }
}

TEST(DegenerateTest, InformationFailsRatherThanAbortsOnOverflow) {
  std::mt19937_64 rng(25);
  const Scenario s = PaperScenario();
  Session session = MakeGeneralSession(s, GeneralMotionOptions(), &rng);
  CalibrationProblem finite(session, TruthParameters(s), ProblemOptions());
  EXPECT_TRUE(finite.Information(nullptr).ok());
  *session.observations[2].tcp_in_sensor = Eigen::Vector3d(1e300, 0.0, 0.0);
  CalibrationProblem overflowing(session, TruthParameters(s), ProblemOptions());
  const StatusOr<Eigen::MatrixXd> information = overflowing.Information(nullptr);
  ASSERT_FALSE(information.ok());
  EXPECT_EQ(information.status().code(), StatusCode::kNotConverged);
}

// The joint estimate's final analysis sums J^T J as the observability's
// evaluation hands it the rows (InformationSum): by hand, rows [1 0 2] and
// [3 0 4] in columns 0 and 2, and [0 5 0] in column 1; a row that does not
// evaluate to a finite number fails as Information() does.
TEST(DegenerateTest, InformationSumIsJacobianTransposeJacobianOrFails) {
  InformationSum sum(3);
  const int two_cols[] = {0, 2};
  const double two_rows[] = {1, 2, 3, 4};
  sum.Add(2, 2, two_cols, two_rows);
  const int one_col[] = {1};
  const double one_row[] = {5};
  sum.Add(1, 1, one_col, one_row);
  EXPECT_EQ(sum.num_rows(), 3);
  StatusOr<Eigen::MatrixXd> information = sum.Take();
  ASSERT_TRUE(information.ok());
  Eigen::Matrix3d expected;
  expected << 10, 0, 14, 0, 25, 0, 14, 0, 20;
  EXPECT_EQ(*information, expected);

  InformationSum overflowing(1);
  const int first_col[] = {0};
  const double huge[] = {1e300};  // Its square overflows.
  overflowing.Add(1, 1, first_col, huge);
  const StatusOr<Eigen::MatrixXd> failed = overflowing.Take();
  ASSERT_FALSE(failed.ok());
  EXPECT_EQ(failed.status().code(), StatusCode::kNotConverged);
}

}  // namespace
}  // namespace beamcal
