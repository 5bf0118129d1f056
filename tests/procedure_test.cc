#include "motions/procedure.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <utility>

#include "bench/simulation.h"
#include "core/session_io.h"
#include "estimator/estimate.h"
#include "motions/plan_io.h"
#include "sim/simulated_cell.h"
#include "tests/sim_util.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

constexpr double kExactMm = 1e-6;

StatusOr<SimulationRun> RunPlan(const std::string& scenario, PlanKind plan, uint64_t seed,
                                double sigma) {
  SimulationOptions o;
  o.scenario = scenario;
  o.seed = seed;
  o.sigma_edge = sigma;
  o.procedure.plan = plan;
  return Simulate(o);
}

TEST(ProcedureTest, PaperPlanNoiseFreeRecoversTheTruthExactly) {
  const StatusOr<SimulationRun> run = RunPlan("paper", PlanKind::kPaper, 1, 0.0);
  ASSERT_TRUE(run.ok()) << run.status().message();
  ASSERT_TRUE(run->procedure.status.ok()) << run->procedure.status.message();
  const Session& s = run->trial.session;
  // Start, two translations (a short first one while the yaw is unknown),
  // the arc, the reorientation in two steps, the small circle.
  int tilt = 0, rotate = 0, arc = 0, reorient = 0, circle = 0;
  for (const Observation& o : s.observations) {
    tilt += o.stage == "tilt";
    rotate += o.stage == "rotate";
    arc += o.stage == "arc";
    reorient += o.stage == "reorient";
    circle += o.stage == "circle";
  }
  EXPECT_GE(tilt, 1);
  EXPECT_EQ(rotate, 1);
  EXPECT_GE(arc, 6);
  EXPECT_EQ(reorient, 2);
  EXPECT_EQ(circle, 7);
  EXPECT_EQ(run->procedure.robot_poses, static_cast<int>(s.observations.size()));
  // Every estimator recovers the truth from exact locates, the joint one
  // from the closed-form and from the linear start alike.
  for (Method m : {Method::kClosedForm, Method::kLinear, Method::kJoint, Method::kJointEdges}) {
    for (Initialization init : {Initialization::kClosedForm, Initialization::kLinear}) {
      EstimateOptions eo;
      eo.method = m;
      eo.joint.initialization = init;
      const StatusOr<CalibrationResult> r = Estimate(s, eo);
      ASSERT_TRUE(r.ok()) << MethodName(m) << ": " << r.status().message();
      EXPECT_LT(r->truth_error->tool_offset_mm[0].second.norm(), kExactMm) << MethodName(m);
      EXPECT_LT(r->truth_error->sensor_p_mm, kExactMm) << MethodName(m);
      EXPECT_LT(r->truth_error->sensor_rot_deg, 1e-6) << MethodName(m);
    }
  }
}

// A plan file says null where its precision is not known, never 0.
TEST(ProcedureTest, PlanFileHasNullWhereThePrecisionIsUnknown) {
  const StatusOr<SimulationRun> run = RunPlan("paper", PlanKind::kPaper, 1, 0.0);
  ASSERT_TRUE(run.ok()) << run.status().message();
  PlanFile plan;
  plan.scenario = "paper";
  plan.run = &run->procedure;
  const StatusOr<std::string> unknown = PlanToJson(plan);
  ASSERT_TRUE(unknown.ok()) << unknown.status().message();
  EXPECT_NE(unknown->find("\"tool_p95_mm\": null"), std::string::npos);
  plan.tool_p95_mm = 0.0125;
  const StatusOr<std::string> known = PlanToJson(plan);
  ASSERT_TRUE(known.ok()) << known.status().message();
  EXPECT_NE(known->find("\"tool_p95_mm\": 0.0125"), std::string::npos);
}

TEST(ProcedureTest, MinimalPlanDeterminesEverythingWithoutAHeightPrior) {
  const StatusOr<SimulationRun> run = RunPlan("random", PlanKind::kMinimal, 3, 0.0);
  ASSERT_TRUE(run.ok()) << run.status().message();
  ASSERT_TRUE(run->procedure.status.ok()) << run->procedure.status.message();
  const Session& s = run->trial.session;
  EXPECT_FALSE(s.priors.sensor_height.has_value());
  EXPECT_LE(run->procedure.robot_poses, 8);
  EXPECT_GE(run->procedure.locates, run->procedure.robot_poses);
  const StatusOr<CalibrationResult> r = Estimate(s, EstimateOptions());
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->rank, 9);
  EXPECT_LT(r->truth_error->tool_offset_mm[0].second.norm(), kExactMm);
}

// Noise-free runs plan like tiny noise (issue 12): the minimal plan's target
// is met once every unknown is determined. It used to plan a session without
// a noise level for 0.01 mm (21 locates on the paper cell, 215 s of cycle
// time, against 5 at sigma_edge 1e-4 mm), and a tiny declared level (1e-6 mm)
// lost the TCP's height to rounding.
TEST(ProcedureTest, NoiseFreeMinimalPlanIsAsShortAsTinyNoise) {
  for (const std::string scenario : {"paper", "random"}) {
    const StatusOr<SimulationRun> tiny = RunPlan(scenario, PlanKind::kMinimal, 2, 1e-4);
    ASSERT_TRUE(tiny.ok() && tiny->procedure.status.ok()) << tiny->procedure.status.message();
    const StatusOr<SimulationRun> exact = RunPlan(scenario, PlanKind::kMinimal, 2, 0.0);
    ASSERT_TRUE(exact.ok() && exact->procedure.status.ok()) << exact->procedure.status.message();
    EXPECT_LE(exact->procedure.locates, tiny->procedure.locates + 1) << scenario;
    EXPECT_EQ(exact->procedure.robot_poses, exact->procedure.locates) << scenario;
    EXPECT_FALSE(exact->trial.session.sensor.TcpSigma().has_value());  // States no noise.
    const StatusOr<CalibrationResult> r = Estimate(exact->trial.session, EstimateOptions());
    ASSERT_TRUE(r.ok()) << r.status().message();
    EXPECT_LT(r->truth_error->tool_offset_mm[0].second.norm(), kExactMm) << scenario;

    const StatusOr<SimulationRun> tinier = RunPlan(scenario, PlanKind::kMinimal, 2, 1e-6);
    ASSERT_TRUE(tinier.ok());
    EXPECT_TRUE(tinier->procedure.status.ok()) << tinier->procedure.status.message();
  }
}

// A cell whose flange is knocked by `bump` (mm, in {B}) from move `after` on:
// the robot or the tool was bumped, and the estimate no longer holds.
class BumpedCell : public Cell {
 public:
  BumpedCell(Cell* inner, int after, const Eigen::Vector3d& bump)
      : inner_(inner), after_(after), bump_(bump) {}
  const SensorSpec& sensor() const override { return inner_->sensor(); }
  const std::vector<Tool>& tools() const override { return inner_->tools(); }
  Status MountTool(const std::string& name) override { return inner_->MountTool(name); }
  Status MoveFlange(const Pose& p) override {
    Pose actual = p;
    if (++moves_ > after_) actual.translation += bump_;
    const Status s = inner_->MoveFlange(actual);
    if (s.ok()) commanded_ = p;
    return s;
  }
  Pose FlangePose() const override { return moves_ == 0 ? inner_->FlangePose() : commanded_; }
  Status MoveAxes(const SensorAxes& q) override { return inner_->MoveAxes(q); }
  SensorAxes Axes() const override { return inner_->Axes(); }
  StatusOr<std::vector<bool>> ReadBeams() override { return inner_->ReadBeams(); }
  StatusOr<std::vector<Edge>> Scan(ScanAxis axis, double to) override {
    return inner_->Scan(axis, to);
  }
  double ElapsedSeconds() const override { return inner_->ElapsedSeconds(); }
  int moves() const { return moves_; }

 private:
  Cell* inner_;
  int after_;
  Eigen::Vector3d bump_;
  int moves_ = 0;
  Pose commanded_;
};

TEST(ProcedureTest, AWrongEstimateStopsTheProcedureBeforeTheNextMove) {
  std::mt19937_64 rng(4);
  const Scenario scenario = PaperScenario(0.01);
  StatusOr<std::unique_ptr<SimulatedCell>> sim =
      SimulatedCell::Create(scenario, SimulatedCellOptions(), &rng);
  ASSERT_TRUE(sim.ok());
  // Knocked by 2 mm (hundreds of sigma) at the 6th robot move, mid-arc.
  BumpedCell cell(sim->get(), 5, Eigen::Vector3d(2.0, -1.0, 0.5));
  ProcedureOptions options;
  const ProcedureResult r = RunProcedure(&cell, SkeletonOf(**sim, false), options);
  ASSERT_FALSE(r.status.ok());
  // Either the TCP lies outside the search its prediction allows (the
  // locate does not find it) or it is found too far from the prediction.
  const std::string& why = r.status.message();
  EXPECT_TRUE(why.find("beyond the search radius") != std::string::npos ||
              why.find("from its prediction") != std::string::npos)
      << why;
  // No move after the locate that revealed it, and what was recorded is a
  // valid session.
  EXPECT_EQ(cell.moves(), 6);
  EXPECT_EQ(r.steps.back().kind, ExecutedStep::Kind::kMoveFlange);
  const StatusOr<std::string> text = SessionToJson(r.session);
  ASSERT_TRUE(text.ok());
  EXPECT_TRUE(ParseSession(*text, "stopped.json").ok());
}

// The innovation gate itself, not the locate's search radius: a bump of
// about 0.1 mm (tens of micrometres beyond the gate, far inside the 1 mm
// search) at one move of the small circle must stop the procedure there with
// the gate's message, and one just inside must pass. ProcedureOptions says
// the gate: a located TCP further than k + 2 sigma from its prediction, i.e.
// innovation^T S^-1 innovation > 3 (k + 2)^2 with S the predicted TCP
// covariance plus the locate's noise. The test computes S on its own from
// the observations before the move (PlanningModel, as the procedure does).
// The cell is noise-free, so the innovation is the bump itself, turned into
// {S}: the scale of the bump that meets the gate is known exactly.
TEST(ProcedureTest, InnovationGateStopsAtTheMoveOfABumpJustBeyondKPlus2Sigma) {
  const Scenario truth = PaperScenario(0.01);
  Scenario exact = truth;
  exact.sensor.sigma_edge.reset();
  auto run = [&](int bumped_move, const Eigen::Vector3d& bump, int* moves) {
    std::mt19937_64 rng(8);
    StatusOr<std::unique_ptr<SimulatedCell>> sim =
        SimulatedCell::Create(exact, SimulatedCellOptions(), &rng);
    EXPECT_TRUE(sim.ok()) << sim.status().message();
    Session skeleton = exact.SessionSkeleton();
    skeleton.sensor.sigma_tcp = 0.005;  // Declared: the gate's scale.
    skeleton.sensor.sigma_tcp_xyz.reset();
    BumpedCell cell(sim->get(), bumped_move - 1, bump);
    ProcedureResult r = RunProcedure(&cell, skeleton, ProcedureOptions());
    *moves = cell.moves();
    return std::make_pair(r, skeleton);
  };
  int moves = 0;
  const auto [unbumped, skeleton] = run(1000, Eigen::Vector3d::Zero(), &moves);
  ASSERT_TRUE(unbumped.status.ok()) << unbumped.status.message();

  // The third-last robot move (on the small circle) and what came before it.
  int move = 0, located_before = 0;
  const int bumped_move = moves - 2;
  Pose flange;
  for (const ExecutedStep& step : unbumped.steps) {
    if (step.kind == ExecutedStep::Kind::kMoveFlange && ++move == bumped_move) {
      flange = step.flange;
      break;
    }
    located_before += step.kind == ExecutedStep::Kind::kLocate;
  }
  ASSERT_EQ(move, bumped_move);
  ASSERT_GT(located_before, 8);
  const ProcedureOptions options;
  PlanningModel model(skeleton, options.prior);
  Session so_far = unbumped.session;
  so_far.observations.clear();
  for (int j = 0; j < located_before; ++j) {
    so_far.observations.push_back(unbumped.session.observations[j]);
    ASSERT_TRUE(model.Update(so_far).ok());
  }
  const Eigen::Matrix3d s =
      model.TcpCovariance(flange, 0) + model.sigma_tcp().cwiseAbs2().asDiagonal().toDenseMatrix();
  const Eigen::Vector3d direction_in_base = Eigen::Vector3d(1.0, -2.0, 0.5).normalized();
  const Eigen::Vector3d direction_in_sensor =
      truth.base_from_sensor.rotation.conjugate() * direction_in_base;
  const double k = options.sigma_factor;
  const double gate_mm = std::sqrt(3.0) * (k + 2.0) /
                         std::sqrt(direction_in_sensor.dot(s.ldlt().solve(direction_in_sensor)));
  std::printf("gate along the bump at move %d: %.4f mm\n", bumped_move, gate_mm);
  ASSERT_GT(gate_mm, 0.03);  // Micrometres of nonlinearity are far below it.
  ASSERT_LT(gate_mm, 0.3);   // And the locate's 1 mm search far above.

  const auto [beyond, ignored] = run(bumped_move, 1.1 * gate_mm * direction_in_base, &moves);
  ASSERT_FALSE(beyond.status.ok());
  EXPECT_NE(beyond.status.message().find("from its prediction"), std::string::npos)
      << beyond.status.message();
  EXPECT_EQ(moves, bumped_move);  // Stopped at the move, before the next.
  EXPECT_EQ(beyond.steps.back().kind, ExecutedStep::Kind::kMoveFlange);

  const auto [inside, ignored_too] = run(bumped_move, 0.9 * gate_mm * direction_in_base, &moves);
  EXPECT_GT(moves, bumped_move) << inside.status.message();  // Passed the gate at the move.
}

// Robot noise in the planner (issue 17): the tool block of the information a
// located TCP adds is R_F^T R_S C^-1 R_S^T R_F, with
// C = S / k + R_S^T (sigma_p^2 I + sigma_rot^2 [a]x [a]x^T) R_S and a = R_F t.
// With isotropic sensor noise S = sigma^2 I it is
// (sigma^2 / k I + sigma_p^2 I + sigma_rot^2 [t]x [t]x^T)^-1 at every pose: for
// the model's tool before any locate, t = (0, 0, 300) (the prior's mean),
// diag(1 / (v + sigma_rot^2 300^2), the same, 1 / v) with
// v = sigma^2 / k + sigma_p^2. So poses differ only through the sensor's
// unknowns (docs/PLANNER.md, "Measured with robot noise").
TEST(ProcedureTest, ToolInformationOfALocatedTcpWithRobotNoiseIsTheSameAtEveryPose) {
  Session skeleton = PaperScenario(0.01).SessionSkeleton();
  skeleton.sensor.sigma_tcp_xyz = Eigen::Vector3d::Constant(0.005);
  skeleton.robot = RobotNoise{0.005, 0.01};
  const PlanningModel model(skeleton, PlanningPrior());
  const int t = model.OffsetIndex(0);
  ASSERT_GE(t, 0);
  const double rot = 0.01 * kDegToRad;
  for (int locates : {1, 4}) {
    const double v = 0.005 * 0.005 / locates + 0.005 * 0.005;
    const Eigen::Vector3d expected(1.0 / (v + rot * rot * 300.0 * 300.0),
                                   1.0 / (v + rot * rot * 300.0 * 300.0), 1.0 / v);
    for (const Eigen::Matrix3d& rotation : {Eigen::Matrix3d(Eigen::Matrix3d::Identity()), RotX(kPi),
                                            Eigen::Matrix3d(RotX(kPi) * RotY(0.6) * RotZ(1.1))}) {
      const Pose flange(Eigen::Quaterniond(rotation), Eigen::Vector3d(100.0, 20.0, 500.0));
      const Eigen::Matrix3d block = model.InformationOf(flange, 0, locates).block<3, 3>(t, t);
      EXPECT_LT((block - Eigen::Matrix3d(expected.asDiagonal())).norm(), 1e-9 * expected.z())
          << "locates " << locates << "\n"
          << block;
    }
  }
}

TEST(ProcedureTest, InfeasiblePosesAreRefusedBeforeTheMove) {
  // A sensor travel too small for the paper's translations: the plan must
  // shrink them or say why, and never command a move the cell refuses.
  std::mt19937_64 rng(5);
  Scenario scenario = PaperScenario(0.01);
  scenario.sensor.travel.x = {-8.0, 8.0};
  scenario.sensor.travel.y = {-8.0, 8.0};
  StatusOr<std::unique_ptr<SimulatedCell>> sim =
      SimulatedCell::Create(scenario, SimulatedCellOptions(), &rng);
  ASSERT_TRUE(sim.ok()) << sim.status().message();
  const ProcedureResult r = RunProcedure(sim->get(), SkeletonOf(**sim, false), ProcedureOptions());
  if (!r.status.ok()) {
    EXPECT_EQ(r.status.message().find("the cell refused"), std::string::npos) << r.status.message();
  }
  for (const Observation& o : r.session.observations) {
    EXPECT_TRUE(scenario.sensor.travel.x.Contains(o.tcp_in_sensor->x()));
    EXPECT_TRUE(scenario.sensor.travel.y.Contains(o.tcp_in_sensor->y()));
  }
}

// The cell starts with the first tool mounted; a plan for a tool of known
// offset would record observations of a tool that is not on the flange.
TEST(ProcedureTest, AMountedToolOfKnownOffsetIsRefusedBeforeAnyMove) {
  std::mt19937_64 rng(6);
  StatusOr<std::unique_ptr<SimulatedCell>> sim =
      SimulatedCell::Create(PaperScenario(0.01), SimulatedCellOptions(), &rng);
  ASSERT_TRUE(sim.ok()) << sim.status().message();
  Session skeleton = SkeletonOf(**sim, false);
  skeleton.tools.front().offset = Eigen::Vector3d(1.0, 2.0, 300.0);
  const double elapsed = (*sim)->ElapsedSeconds();
  const ProcedureResult r = RunProcedure(sim->get(), skeleton, ProcedureOptions());
  EXPECT_EQ(r.status.code(), StatusCode::kInvalidInput) << r.status.message();
  EXPECT_TRUE(r.session.observations.empty());
  EXPECT_EQ((*sim)->ElapsedSeconds(), elapsed);
}

// Options out of their bounds are refused naming the field (issue 18).
TEST(ProcedureTest, OptionsCheckNamesTheField) {
  EXPECT_TRUE(ProcedureOptions().Check().ok());
  ProcedureOptions o;
  o.max_tilt_deg = 95.0;
  EXPECT_THAT(o.Check().message(), testing::HasSubstr("max_tilt_deg"));
  o = ProcedureOptions();
  o.target_mm = NAN;
  EXPECT_THAT(o.Check().message(), testing::HasSubstr("target_mm"));
  o = ProcedureOptions();
  o.locate.rescans = -1;
  EXPECT_THAT(o.Check().message(), testing::HasSubstr("rescans"));
  std::mt19937_64 rng(7);
  StatusOr<std::unique_ptr<SimulatedCell>> sim =
      SimulatedCell::Create(PaperScenario(0.01), SimulatedCellOptions(), &rng);
  ASSERT_TRUE(sim.ok());
  o.max_tilt_deg = 95.0;
  const ProcedureResult r = RunProcedure(sim->get(), SkeletonOf(**sim, false), o);
  EXPECT_EQ(r.status.code(), StatusCode::kInvalidInput);
  EXPECT_TRUE(r.session.observations.empty());
}

// A run given the first n observations of another run of the same plan
// replays them (no cell operation) and goes on: noise-free, the session is
// the uninterrupted one; a log of another plan is refused before any move.
TEST(ProcedureTest, ALoggedSessionIsReplayedAndTheRunGoesOn) {
  auto run = [](const Session& session, PlanKind plan, double* elapsed) {
    std::mt19937_64 rng(8);
    StatusOr<std::unique_ptr<SimulatedCell>> sim =
        SimulatedCell::Create(PaperScenario(0.0), SimulatedCellOptions(), &rng);
    CHECK(sim.ok());
    ProcedureOptions options;
    options.plan = plan;
    ProcedureResult r = RunProcedure(sim->get(), session, options);
    *elapsed = (*sim)->ElapsedSeconds();
    return r;
  };
  std::mt19937_64 rng(8);
  StatusOr<std::unique_ptr<SimulatedCell>> sim =
      SimulatedCell::Create(PaperScenario(0.0), SimulatedCellOptions(), &rng);
  ASSERT_TRUE(sim.ok());
  const Session skeleton = SkeletonOf(**sim, false);
  double elapsed_full = 0.0;
  const ProcedureResult full = run(skeleton, PlanKind::kPaper, &elapsed_full);
  ASSERT_TRUE(full.status.ok()) << full.status.message();
  const size_t n = full.session.observations.size();
  for (const size_t logged : {size_t{1}, n / 2, n}) {
    Session log = full.session;
    log.observations.resize(logged);
    double elapsed = 0.0;
    const ProcedureResult resumed = run(log, PlanKind::kPaper, &elapsed);
    ASSERT_TRUE(resumed.status.ok()) << resumed.status.message();
    ASSERT_EQ(resumed.session.observations.size(), n);
    for (size_t i = 0; i < n; ++i) {
      EXPECT_EQ(resumed.session.observations[i].id, full.session.observations[i].id);
      EXPECT_LT((resumed.session.observations[i].base_from_flange.translation -
                 full.session.observations[i].base_from_flange.translation)
                    .norm(),
                1e-6);
    }
    // Replayed locates cost the cell nothing.
    if (logged == n) {
      EXPECT_EQ(elapsed, 0.0);
    }
  }
  Session other = full.session;
  other.observations.resize(3);
  double elapsed = 0.0;
  const ProcedureResult refused = run(other, PlanKind::kMinimal, &elapsed);
  EXPECT_EQ(refused.status.code(), StatusCode::kInvalidInput) << refused.status.message();
  EXPECT_THAT(refused.status.message(), testing::HasSubstr("logged observation"));
  EXPECT_EQ(elapsed, 0.0);
}

// A robot that does not reach the commanded pose stops the run before the
// next operation.
class OffTargetCell : public BumpedCell {
 public:
  using BumpedCell::BumpedCell;
  Pose FlangePose() const override {
    Pose p = BumpedCell::FlangePose();
    if (moves() > 0) p.translation.x() += 1.5;
    return p;
  }
};

TEST(ProcedureTest, AReachedPoseOffTheCommandedOneStopsTheRun) {
  std::mt19937_64 rng(9);
  StatusOr<std::unique_ptr<SimulatedCell>> sim =
      SimulatedCell::Create(PaperScenario(0.01), SimulatedCellOptions(), &rng);
  ASSERT_TRUE(sim.ok());
  OffTargetCell cell(sim->get(), 1000, Eigen::Vector3d::Zero());
  const ProcedureResult r = RunProcedure(&cell, SkeletonOf(**sim, false), ProcedureOptions());
  EXPECT_THAT(r.status.message(), testing::HasSubstr("from the commanded one"));
  EXPECT_EQ(cell.moves(), 1);
  EXPECT_EQ(r.session.observations.size(), 1u);
}

}  // namespace
}  // namespace beamcal
