// End to end: beamcal simulate --device=fixed-beam and estimate of what it
// wrote (joint from the classic start, the latency estimated; classic).
#include <gtest/gtest.h>

#include <filesystem>

#include "core/result_io.h"
#include "core/session_io.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

namespace fs = std::filesystem;

class FixedBeamCliTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = MakeTempDir(); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string dir_;
};

TEST_F(FixedBeamCliTest, SimulatesAndEstimatesAFork) {
  const std::string session = dir_ + "/fork.json", result = dir_ + "/result.json";
  const CommandOutput simulate = RunBeamcal(
      "simulate --device=fixed-beam --scenario=random --seed=4 --fork-beams=3 "
      "--fork-gap-mm=5 --latency-ms=2 --speed-mm-s=150 --out=" +
      session);
  ASSERT_EQ(simulate.exit_code, 0) << simulate.err;
  const StatusOr<Session> s = ReadSessionFile(session);
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_FALSE(s->sensor.has_travel);
  EXPECT_EQ(s->sensor.NumBeams(), 3);
  const CommandOutput estimate =
      RunBeamcal("estimate --estimate-latency --session=" + session + " --out=" + result);
  ASSERT_EQ(estimate.exit_code, 0) << estimate.err;
  const StatusOr<CalibrationResult> r = ReadResultFile(result);
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_TRUE(r->sensor_latency_ms.has_value());
  // Noise-free: exact (the solver's tolerance).
  EXPECT_NEAR(*r->sensor_latency_ms, 2.0, 1e-6);
  // The classic method does not model the latency: 2 ms at 150 mm/s moves
  // the one-way tip edges 0.3 mm, 30 times the declared 0.01 mm: refused.
  const CommandOutput classic =
      RunBeamcal("estimate --method=classic --session=" + session + " --out=" + result);
  EXPECT_EQ(classic.exit_code, 4) << classic.err;
}

TEST_F(FixedBeamCliTest, RefusesTheActuatedSensorsFlags) {
  const CommandOutput r =
      RunBeamcal("simulate --device=fixed-beam --robot-mm=0.02 --out=" + dir_ + "/x.json");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--robot-mm"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ + "/x.json"));
  EXPECT_EQ(RunBeamcal("simulate --device=fixed --out=" + dir_ + "/x.json").exit_code, 2);
  EXPECT_EQ(
      RunBeamcal("simulate --device=fixed-beam --fork-beams=1 --out=" + dir_ + "/x.json").exit_code,
      2);
}

TEST_F(FixedBeamCliTest, DemoShowsTheClassicMethodBesideTheJointEstimate) {
  const CommandOutput demo = RunBeamcal("demo --device=fixed-beam");
  ASSERT_EQ(demo.exit_code, 0) << demo.err;
  for (const char* text :
       {"truth", "classic", "joint +latency", "passes", "cycle time", "|dt| mm", "latency ms"})
    EXPECT_NE(demo.out.find(text), std::string::npos) << text;
  EXPECT_EQ(demo.out.find("failed"), std::string::npos) << demo.out;
  // 3 ms at 100 mm/s puts the one-way tip edges 0.3 mm late, 30 sigma: the
  // methods that do not model the latency are refused, the one that
  // estimates it is not.
  const CommandOutput late = RunBeamcal("demo --device=fixed-beam --latency-ms=3");
  ASSERT_EQ(late.exit_code, 0) << late.err;
  EXPECT_NE(late.out.find("classic failed: "), std::string::npos) << late.out;
  EXPECT_NE(late.out.find("joint failed: "), std::string::npos) << late.out;
  EXPECT_EQ(late.out.find("joint +latency failed"), std::string::npos) << late.out;
}

TEST_F(FixedBeamCliTest, DemoRefusesTheFixedBeamFlagsWithoutTheDevice) {
  for (const char* args : {"demo --latency-ms=3", "demo --speed-mm-s=50"}) {
    const CommandOutput r = RunBeamcal(args);
    EXPECT_EQ(r.exit_code, 2) << args;
    EXPECT_NE(r.err.find("is for demo --device=fixed-beam"), std::string::npos) << r.err;
  }
  EXPECT_EQ(RunBeamcal("demo --device=fixed-beam --speed-mm-s=0").exit_code, 2);
  EXPECT_EQ(RunBeamcal("demo --device=fixed-beam --sigma-edge=0").exit_code, 2);
  EXPECT_EQ(RunBeamcal("demo --device=fixed").exit_code, 2);
}

// Sensor targets as well as the tool's: the planner adds passes until its
// estimate's own covariance meets them, so the estimate of what it wrote
// (noise-free, its covariance at the declared sigma_edge) has sensor sigmas
// within them.
TEST_F(FixedBeamCliTest, MinimalPlanWithSensorTargetsMeetsThem) {
  const std::string tool_only = dir_ + "/tool.json", both = dir_ + "/both.json";
  const std::string common =
      "simulate --device=fixed-beam --scenario=random --seed=3 --plan=minimal --jitter-ms=0 ";
  ASSERT_EQ(RunBeamcal(common + "--out=" + tool_only).exit_code, 0);
  const CommandOutput r =
      RunBeamcal(common + "--sensor-rot-sigma-deg=0.05 --sensor-p-sigma-mm=0.01 --out=" + both);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const StatusOr<Session> a = ReadSessionFile(tool_only);
  const StatusOr<Session> b = ReadSessionFile(both);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GT(b->observations.size(), a->observations.size());
  const std::string result = dir_ + "/result.json";
  ASSERT_EQ(RunBeamcal("estimate --session=" + both + " --out=" + result).exit_code, 0);
  const StatusOr<CalibrationResult> e = ReadResultFile(result);
  ASSERT_TRUE(e.ok()) << e.status().message();
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(e->sensor_rot_sigma_deg[i] && e->sensor_p_sigma[i]);
    EXPECT_LE(*e->sensor_rot_sigma_deg[i], 0.05) << i;
    EXPECT_LE(*e->sensor_p_sigma[i], 0.01) << i;
  }
  // Not without the planner, nor for the actuated sensor.
  EXPECT_EQ(
      RunBeamcal("simulate --device=fixed-beam --sensor-p-sigma-mm=0.01 --out=" + both).exit_code,
      2);
  EXPECT_EQ(RunBeamcal("simulate --sensor-p-sigma-mm=0.01 --out=" + both).exit_code, 2);
}

// The planner's passes: fewer than the standard pattern's 36, noise-free
// (--jitter-ms=0), so the estimate of what it wrote is the cell exactly,
// and it reports the precision it reached.
TEST_F(FixedBeamCliTest, MinimalPlanWritesFewerPassesThatDetermineTheCell) {
  const std::string session = dir_ + "/plan.json", result = dir_ + "/result.json";
  const CommandOutput simulate = RunBeamcal(
      "simulate --device=fixed-beam --scenario=random --seed=3 --plan=minimal --target-mm=0.02 "
      "--jitter-ms=0 --out=" +
      session);
  ASSERT_EQ(simulate.exit_code, 0) << simulate.err;
  EXPECT_NE(simulate.out.find("minimal plan (target p95 0.020 mm, predicted 0.0"),
            std::string::npos)
      << simulate.out;
  const StatusOr<Session> s = ReadSessionFile(session);
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_GT(s->observations.size(), 8u);  // More than the seed at 0.02 mm.
  EXPECT_LT(s->observations.size(), 36u);
  const CommandOutput estimate = RunBeamcal("estimate --session=" + session + " --out=" + result);
  ASSERT_EQ(estimate.exit_code, 0) << estimate.err;
  const StatusOr<CalibrationResult> r = ReadResultFile(result);
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_TRUE(s->truth.has_value() && s->truth->Tool("pin"));
  EXPECT_LT((r->tools[0].offset - *s->truth->Tool("pin")).norm(), 1e-6);
  // The planner's flags without it, and an unknown plan: exit 2.
  EXPECT_EQ(RunBeamcal("simulate --device=fixed-beam --target-mm=0.02 --out=" + dir_ + "/x.json")
                .exit_code,
            2);
  EXPECT_EQ(
      RunBeamcal("simulate --device=fixed-beam --plan=check --out=" + dir_ + "/x.json").exit_code,
      2);
}

}  // namespace
}  // namespace beamcal
