// End-to-end: beamcal simulate, estimate (file, folder, methods, exit codes,
// --allow-partial), plan and demo through the program.
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "core/session_io.h"
#include "sim/synthetic.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

namespace fs = std::filesystem;

class CliEstimateTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = MakeTempDir(); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  std::string dir_;
};

TEST_F(CliEstimateTest, SimulateThenEstimateEveryMethod) {
  const CommandOutput sim =
      RunBeamcal("simulate --scenario=paper --plan=paper --seed=3 --out=" + Path("s.json"));
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  for (const char* method :
       {"joint", "joint-edges", "closed-form", "closed-form-hyper", "linear"}) {
    const std::string out = Path(std::string(method) + ".json");
    const CommandOutput r = RunBeamcal("estimate --session=" + Path("s.json") +
                                       " --method=" + method + " --out=" + out);
    ASSERT_EQ(r.exit_code, 0) << method << ": " << r.err;
    EXPECT_NE(r.out.find("truth error"), std::string::npos) << r.out;
    const StatusOr<CalibrationResult> result = ReadResultFile(out);
    ASSERT_TRUE(result.ok()) << result.status().message();
    EXPECT_EQ(result->method, method);
    ASSERT_TRUE(result->truth_error.has_value());
    // sigma_edge 0.01 mm: every method is within 0.2 mm (the closed form's
    // tool error is ~0.02 mm RMS, the joint's ~0.003 mm).
    EXPECT_LT(result->truth_error->tool_offset_mm[0].second.norm(), 0.2) << method;
  }
}

TEST_F(CliEstimateTest, UnobservableIsExit3NamingTheMotionAndAllowPartialGivesNulls) {
  // TCP held at one sensor point (pivot-like): rotation undetermined.
  std::mt19937_64 rng(9);
  const Scenario s = RandomScenario(&rng);
  Session session = s.SessionSkeleton();
  session.sensor.sigma_tcp = 0.01;
  const Eigen::Vector3d tcp = TrueTcpInSensor(s, s.start_base_from_flange);
  for (int j = 0; j < 8; ++j) {
    const Eigen::Quaterniond r(
        Eigen::AngleAxisd(0.05 * j, Eigen::Vector3d(1, j % 2, 0).normalized()) *
        s.start_base_from_flange.rotation);
    session.observations.push_back(PointObservation(s, FlangeForTcp(s, r, tcp),
                                                    "p" + std::to_string(j),
                                                    Eigen::Vector3d::Constant(0.01), &rng));
  }
  ASSERT_TRUE(WriteSessionFile(session, Path("pivot.json")).ok());
  const CommandOutput refused =
      RunBeamcal("estimate --session=" + Path("pivot.json") + " --out=" + Path("r.json"));
  EXPECT_EQ(refused.exit_code, 3);
  EXPECT_NE(refused.err.find("pivot-like"), std::string::npos) << refused.err;
  EXPECT_FALSE(fs::exists(Path("r.json")));  // Nothing written on failure.

  const CommandOutput partial = RunBeamcal(
      "estimate --allow-partial --session=" + Path("pivot.json") + " --out=" + Path("r.json"));
  ASSERT_EQ(partial.exit_code, 0) << partial.err;
  const std::string json = ReadAll(Path("r.json"));
  EXPECT_NE(json.find("\"rot_deg\": [\n   null,\n   null,\n   null\n  ]"), std::string::npos)
      << json.substr(0, 800);
  const StatusOr<CalibrationResult> r = ReadResultFile(Path("r.json"));
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->rank, 6);
  EXPECT_FALSE(r->unobservable.empty());
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(r->tools[0].sigma[i].has_value());

  // The closed form needs the paper's motions: exit 3 naming them.
  const CommandOutput closed =
      RunBeamcal("estimate --method=closed-form --session=" + Path("pivot.json"));
  EXPECT_EQ(closed.exit_code, 3);
  EXPECT_NE(closed.err.find("translations"), std::string::npos) << closed.err;
}

TEST_F(CliEstimateTest, FolderOfSessionsWritesOneResultEach) {
  fs::create_directories(Path("in"));
  for (int seed : {1, 2}) {
    const CommandOutput sim =
        RunBeamcal("simulate --scenario=random --plan=minimal --seed=" + std::to_string(seed) +
                   " --out=" + Path("in/s" + std::to_string(seed) + ".json"));
    ASSERT_EQ(sim.exit_code, 0) << sim.err;
  }
  const CommandOutput r = RunBeamcal("estimate --session=" + Path("in") + " --out=" + Path("out"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(ReadResultFile(Path("out/s1.json")).ok());
  EXPECT_TRUE(ReadResultFile(Path("out/s2.json")).ok());
  // --out must not overwrite the sessions.
  EXPECT_EQ(RunBeamcal("estimate --session=" + Path("in") + " --out=" + Path("in")).exit_code, 2);
}

// --estimate-robot-noise: a session of a noisy robot that does not say so
// is answered with the robot's noise estimated (notes.noise_components);
// a session that declares it, a method without a joint fit, and an actuated
// sensor's raw edges are exit 2.
TEST_F(CliEstimateTest, EstimateRobotNoise) {
  const CommandOutput sim = RunBeamcal(
      "simulate --scenario=paper --plan=paper --seed=3 --robot-mm=0.02 --robot-deg=0.005 --out=" +
      Path("declared.json"));
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  StatusOr<Session> session = ReadSessionFile(Path("declared.json"));
  ASSERT_TRUE(session.ok() && session->robot.has_value());
  session->robot.reset();
  ASSERT_TRUE(WriteSessionFile(*session, Path("s.json")).ok());
  const std::string estimate = "estimate --estimate-robot-noise --session=";
  const CommandOutput r = RunBeamcal(estimate + Path("s.json") + " --out=" + Path("r.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const StatusOr<CalibrationResult> result = ReadResultFile(Path("r.json"));
  ASSERT_TRUE(result.ok()) << result.status().message();
  const auto note = std::find_if(result->notes.begin(), result->notes.end(),
                                 [](const auto& n) { return n.first == "noise_components"; });
  ASSERT_NE(note, result->notes.end());
  EXPECT_NE(note->second.find("robot.sigma_p"), std::string::npos) << note->second;
  EXPECT_EQ(RunBeamcal(estimate + Path("declared.json")).exit_code, 2);
  EXPECT_EQ(RunBeamcal(estimate + Path("s.json") + " --method=linear").exit_code, 2);
  const CommandOutput edges = RunBeamcal(estimate + Path("s.json") + " --method=joint-edges");
  EXPECT_EQ(edges.exit_code, 2);
  EXPECT_NE(edges.err.find("method joint"), std::string::npos) << edges.err;
}

TEST_F(CliEstimateTest, PlanAndDemo) {
  const CommandOutput plan =
      RunBeamcal("plan --scenario=paper --plan=minimal --out=" + Path("plan.json"));
  ASSERT_EQ(plan.exit_code, 0) << plan.err;
  const std::string json = ReadAll(Path("plan.json"));
  EXPECT_NE(json.find("\"format\": \"beamcal-plan\""), std::string::npos);
  EXPECT_NE(json.find("\"tool_p95_mm\""), std::string::npos);
  const CommandOutput demo = RunBeamcal("demo");
  ASSERT_EQ(demo.exit_code, 0) << demo.err;
  for (const char* text : {"truth", "closed-form", "joint", "robot poses", "cycle time", "|dt| mm"})
    EXPECT_NE(demo.out.find(text), std::string::npos) << text;
}

}  // namespace
}  // namespace beamcal
