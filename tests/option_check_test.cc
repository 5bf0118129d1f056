// Options say what is wrong: every options struct's Check() names the failing
// field and its bound (core/option_check.h), and the entry points that take
// options pass the message on as bad input (exit 2 at the CLI).
#include "core/option_check.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "bench/arc_sweep.h"
#include "bench/monte_carlo.h"
#include "bench/simulation.h"
#include "estimator/calibration_problem.h"
#include "estimator/circle_fit.h"
#include "estimator/closed_form.h"
#include "estimator/estimate.h"
#include "estimator/linear_initializer.h"
#include "estimator/motion_analysis.h"
#include "estimator/observability.h"
#include "estimator/tool_check.h"
#include "motions/check_plan.h"
#include "motions/planning_model.h"
#include "sim/scenario.h"
#include "sim/simulated_cell.h"
#include "sim/synthetic.h"

namespace beamcal {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

void ExpectRefused(const Status& status, const std::string& message) {
  EXPECT_EQ(status.code(), StatusCode::kInvalidInput) << status.message();
  EXPECT_EQ(status.message(), message);
}

TEST(OptionCheckTest, FirstFailingBoundIsNamedAndNaNFailsEveryBound) {
  EXPECT_TRUE(OptionCheck("X").Greater("a", 1.0, 0.0).AtMost("b", 1.0, 1.0).status().ok());
  ExpectRefused(OptionCheck("X").Greater("a", 0.0, 0.0).Less("b", 5.0, 1.0), "X.a: 0 is not > 0");
  ExpectRefused(OptionCheck("X").Greater("a", 1.0, 0.0).Less("b", 5.0, 1.0), "X.b: 5 is not < 1");
  ExpectRefused(OptionCheck("X").AtLeast("a", -0.5, 0.0), "X.a: -0.5 is not >= 0");
  ExpectRefused(OptionCheck("X").AtMost("a", 2.0, 1.0), "X.a: 2 is not <= 1");
  ExpectRefused(OptionCheck("X").AtLeast("a", kNaN, -1e300), "X.a: nan is not >= -1e+300");
  ExpectRefused(OptionCheck("X").AtMost("a", kNaN, 1e300), "X.a: nan is not <= 1e+300");
  ExpectRefused(OptionCheck("X").That(false, "list", "must not be empty"),
                "X.list: must not be empty");
  ExpectRefused(OptionCheck("Outer").Member("inner", OptionCheck("Inner").Greater("n", 0, 0)),
                "Outer.inner: Inner.n: 0 is not > 0");
}

TEST(OptionCheckTest, DefaultsPass) {
  EXPECT_TRUE(CircleFitOptions().Check().ok()) << CircleFitOptions().Check().message();
  EXPECT_TRUE(ProblemOptions().Check().ok());
  EXPECT_TRUE(LinearInitializerOptions().Check().ok());
  EXPECT_TRUE(ObservabilityOptions().Check().ok());
  EXPECT_TRUE(MotionOptions().Check().ok());
  EXPECT_TRUE(ClosedFormOptions().Check().ok());
  EXPECT_TRUE(EstimateOptions().Check().ok());
  EXPECT_TRUE(PlanningPrior().Check().ok());
  EXPECT_TRUE(SimulatedCellOptions().Check().ok());
  EXPECT_TRUE(SimulationOptions().Check().ok());
  EXPECT_TRUE(BenchOptions().Check().ok());
  EXPECT_TRUE(ArcSweepOptions().Check().ok());
  EXPECT_TRUE(ToolCheckOptions().Check().ok());
  EXPECT_TRUE(CheckPlanOptions().Check().ok());
}

TEST(OptionCheckTest, EachStructNamesItsFailingField) {
  CircleFitOptions fit;
  fit.geometric_seed = CircleFitMethod::kGeometric;
  ExpectRefused(fit.Check(),
                "CircleFitOptions.geometric_seed: must be an algebraic fit, not geometric");
  fit = CircleFitOptions();
  fit.max_iterations = 0;
  ExpectRefused(fit.Check(), "CircleFitOptions.max_iterations: 0 is not > 0");

  ProblemOptions problem;
  problem.sigma_tcp.y() = -1.0;
  ExpectRefused(problem.Check(), "ProblemOptions.sigma_tcp[1]: -1 is not > 0");
  problem = ProblemOptions();
  problem.sigma_edge = kNaN;
  ExpectRefused(problem.Check(), "ProblemOptions.sigma_edge: nan is not > 0");

  LinearInitializerOptions linear;
  linear.rank_tolerance = 0.0;
  ExpectRefused(linear.Check(), "LinearInitializerOptions.rank_tolerance: 0 is not > 0");

  ObservabilityOptions observability;
  observability.weak_sigma_mm = -2.0;
  ExpectRefused(observability.Check(), "ObservabilityOptions.weak_sigma_mm: -2 is not > 0");

  MotionOptions motions;
  motions.same_axis_deg = 0.0;
  ExpectRefused(motions.Check(), "MotionOptions.same_axis_deg: 0 is not > 0");

  ClosedFormOptions closed;
  closed.min_translation_angle_deg = 95.0;
  ExpectRefused(closed.Check(), "ClosedFormOptions.min_translation_angle_deg: 95 is not <= 90");
  closed = ClosedFormOptions();
  closed.motions.vertical_deg = -1.0;
  ExpectRefused(closed.Check(),
                "ClosedFormOptions.motions: MotionOptions.vertical_deg: -1 is not > 0");

  EstimateOptions estimate;
  estimate.joint.loss_scale = 0.0;
  ExpectRefused(estimate.Check(),
                "EstimateOptions.joint: JointEstimatorOptions.loss_scale: 0 is not > 0");

  PlanningPrior prior;
  prior.yaw_sigma_deg = 0.0;
  ExpectRefused(prior.Check(), "PlanningPrior.yaw_sigma_deg: 0 is not > 0");

  SimulatedCellOptions cell;
  cell.spurious_probability = 1.5;
  ExpectRefused(cell.Check(), "SimulatedCellOptions.spurious_probability: 1.5 is not <= 1");

  SimulationOptions simulation;
  simulation.scenario = "moon";
  ExpectRefused(simulation.Check(),
                "SimulationOptions.scenario: \"moon\" is not one of paper, random");
  simulation = SimulationOptions();
  simulation.cell.scan_speed_mm_s = 0.0;
  ExpectRefused(simulation.Check(),
                "SimulationOptions.cell: SimulatedCellOptions.scan_speed_mm_s: 0 is not > 0");

  BenchOptions bench;
  bench.methods.clear();
  ExpectRefused(bench.Check(), "BenchOptions.methods: must not be empty");

  ArcSweepOptions arc;
  arc.points = 2;
  ExpectRefused(arc.Check(), "ArcSweepOptions.points: 2 is not >= 3");
}

// Each bound of the check's options, one field spoiled at a time (the
// message as the CLI passes it on).
template <typename Options>
struct Spoiled {
  void (*spoil)(Options*);
  std::string expected;
};

template <typename Options>
void ExpectEachRefused(const std::vector<Spoiled<Options>>& cases) {
  for (const Spoiled<Options>& c : cases) {
    Options options;
    c.spoil(&options);
    const Status status = options.Check();
    EXPECT_EQ(status.code(), StatusCode::kInvalidInput) << c.expected;
    EXPECT_EQ(status.message().substr(0, c.expected.size()), c.expected) << status.message();
  }
}

TEST(OptionCheckTest, ToolCheckOptionsNameEachBound) {
  using O = ToolCheckOptions;
  ExpectEachRefused<O>({
      {[](O* o) { o->tolerance_mm = 0.0; }, "ToolCheckOptions.tolerance_mm: 0 is not > 0"},
      {[](O* o) { o->tolerance_mm = kNaN; }, "ToolCheckOptions.tolerance_mm: nan is not > 0"},
      {[](O* o) { o->tolerance_mm = std::numeric_limits<double>::infinity(); },
       "ToolCheckOptions.tolerance_mm: must be finite"},
      {[](O* o) { o->alpha = 0.0; }, "ToolCheckOptions.alpha: 0 is not > 0"},
      {[](O* o) { o->alpha = 1.0; }, "ToolCheckOptions.alpha: 1 is not < 1"},
      {[](O* o) { o->rank_tolerance = 0.0; }, "ToolCheckOptions.rank_tolerance: 0 is not > 0"},
      {[](O* o) { o->rank_tolerance = 1.0; }, "ToolCheckOptions.rank_tolerance: 1 is not < 1"},
      {[](O* o) { o->solver.max_num_iterations = -1; }, "ToolCheckOptions.solver: "},
  });
}

TEST(OptionCheckTest, CheckPlanOptionsNameEachBound) {
  using O = CheckPlanOptions;
  ExpectEachRefused<O>({
      {[](O* o) { o->detect_mm = 0.0; }, "CheckPlanOptions.detect_mm: 0 is not > 0"},
      {[](O* o) { o->power = 0.0; }, "CheckPlanOptions.power: 0 is not > 0"},
      {[](O* o) { o->power = 1.0; }, "CheckPlanOptions.power: 1 is not < 1"},
      {[](O* o) { o->alpha = -0.01; }, "CheckPlanOptions.alpha: -0.01 is not > 0"},
      {[](O* o) { o->alpha = 1.0; }, "CheckPlanOptions.alpha: 1 is not < 1"},
      {[](O* o) { o->max_locates = 0; }, "CheckPlanOptions.max_locates: 0 is not >= 1"},
      {[](O* o) { o->tcp_in_sensor.y() = kNaN; }, "CheckPlanOptions.tcp_in_sensor: must be finite"},
      {[](O* o) { o->spread_mm = -1.0; }, "CheckPlanOptions.spread_mm: -1 is not >= 0"},
      {[](O* o) { o->tilt_deg = -1.0; }, "CheckPlanOptions.tilt_deg: -1 is not >= 0"},
      {[](O* o) { o->tilt_deg = 80.0; }, "CheckPlanOptions.tilt_deg: 80 is not < 80"},
      {[](O* o) { o->sigma_tcp.x() = 0.0; }, "CheckPlanOptions.sigma_tcp[0]: 0 is not > 0"},
      {[](O* o) { o->sigma_tcp.y() = -1.0; }, "CheckPlanOptions.sigma_tcp[1]: -1 is not > 0"},
      {[](O* o) { o->sigma_tcp.z() = kNaN; }, "CheckPlanOptions.sigma_tcp[2]: nan is not > 0"},
      {[](O* o) { o->move_s = -1.0; }, "CheckPlanOptions.move_s: -1 is not >= 0"},
      {[](O* o) { o->locate_s = -2.0; }, "CheckPlanOptions.locate_s: -2 is not >= 0"},
  });
}

// The entry points that return a Status pass their options' message on.
TEST(OptionCheckTest, EntryPointsPassTheMessageOn) {
  CircleFitOptions fit;
  fit.step_tolerance = 0.0;
  ExpectRefused(FitCircle(Eigen::Matrix2Xd::Random(2, 5), fit).status(),
                "CircleFitOptions.step_tolerance: 0 is not > 0");

  std::mt19937_64 rng(1);
  const Scenario paper = PaperScenario();
  const Session session = MakeGeneralSession(paper, GeneralMotionOptions(), &rng);
  LinearInitializerOptions linear;
  linear.coplanar_ratio = -1.0;
  ExpectRefused(LinearInitialize(session, LocatedPoints(session), linear).status(),
                "LinearInitializerOptions.coplanar_ratio: -1 is not > 0");

  ClosedFormOptions closed;
  closed.circle_fit.coincident_tolerance_mm = -1.0;
  ExpectRefused(EstimateClosedForm(session, closed).status(),
                "ClosedFormOptions.circle_fit: CircleFitOptions.coincident_tolerance_mm: -1 is "
                "not >= 0");

  EstimateOptions estimate;
  estimate.joint.max_whitened_rms = -1.0;
  ExpectRefused(Estimate(session, estimate).status(),
                "EstimateOptions.joint: JointEstimatorOptions.max_whitened_rms: -1 is not > 0");

  SimulationOptions simulation;
  simulation.beam_width = -0.1;
  ExpectRefused(Simulate(simulation).status(), "SimulationOptions.beam_width: -0.1 is not >= 0");

  SimulatedCellOptions cell;
  cell.latency_s = -1.0;
  ExpectRefused(SimulatedCell::Create(paper, cell, &rng).status(),
                "simulated cell: SimulatedCellOptions.latency_s: -1 is not >= 0");

  // The check's entry points refuse their options before reading anything
  // (they used to abort on a CHECK).
  ToolCheckOptions check;
  check.alpha = 2.0;
  ExpectRefused(CheckTools(CalibrationResult(), session, check).status(),
                "ToolCheckOptions.alpha: 2 is not < 1");
  ExpectRefused(
      PredictToolCheck(CalibrationResult(), session, Eigen::Vector3d::Constant(0.01), check)
          .status(),
      "ToolCheckOptions.alpha: 2 is not < 1");
  CheckPlanOptions plan;
  plan.power = 1.5;
  ExpectRefused(PlanCheck(CalibrationResult(), plan).status(),
                "CheckPlanOptions.power: 1.5 is not < 1");
}

}  // namespace
}  // namespace beamcal
