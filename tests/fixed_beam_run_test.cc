// beamcal run on a fixed-beam session against `sim-driver --device=fixed-beam`
// (the pass request): the estimate at the truth, a stopped run that keeps
// every completed pass and resumes to the uninterrupted run, bad pass answers
// refused naming the request and the field; and the pass answer's reader on
// hand-made lines.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <regex>
#include <string>
#include <vector>

#include "core/json_reader.h"
#include "core/result_io.h"
#include "core/session_io.h"
#include "driver/protocol.h"
#include "tests/run_util.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

const std::string kBin = BEAMCAL_BIN_PATH;

// The fork unit of sim-driver, seed 3, with `extra` flags.
std::string Driver(const std::string& extra = "") {
  return "exec:" + kBin + " sim-driver --device=fixed-beam --seed=3" +
         (extra.empty() ? "" : " " + extra);
}

class FixedBeamRunTest : public RunLogTest {
 protected:
  // A fresh run log: the fork's header with its nominal tool offset.
  std::string Header(const std::string& name) {
    const std::string log = Path(name);
    const CommandOutput r = RunBeamcal("sim-driver --device=fixed-beam --seed=3 --header=" + log);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return log;
  }
};

// The search pattern: 4 orientations x (2 depths x 2 offsets x 2 ways + a
// tip pass) = 36 passes; hello + 36 passes + bye = 38 requests.
constexpr int kPasses = 36;

// With 0.1 ms of timing jitter at 100 mm/s the latched positions are off by
// 0.01 mm along the path: the declared sigma_edge. The result's sigma is the
// bound the estimate meets; each TCP component within 4 of its sigma (a
// 6e-5 chance per component for a Gaussian error; the seed is fixed).
TEST_F(FixedBeamRunTest, RunsTheSearchPatternAndEstimatesTheToolAtTheTruth) {
  const std::string log = Header("log.json");
  const CommandOutput r = Run(log, Driver("--jitter-ms=0.1"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(RequestsIn(r.out), kPasses + 2);
  EXPECT_NE(r.out.find("-> 2 {\"op\":\"pass\""), std::string::npos);
  EXPECT_EQ(r.out.find("nan"), std::string::npos);
  StatusOr<Session> session = ReadSessionFile(log);
  ASSERT_TRUE(session.ok()) << session.status().message();
  EXPECT_EQ(session->observations.size(), static_cast<size_t>(kPasses));
  // The nominal pose the passes were laid out for is in the log.
  ASSERT_TRUE(session->nominal && session->nominal->base_from_sensor);
  StatusOr<CalibrationResult> result = ReadResultFile(Path("result.json"));
  ASSERT_TRUE(result.ok()) << result.status().message();
  ASSERT_EQ(result->tools.size(), 1u);
  const ToolResult& tool = result->tools.front();
  const Eigen::Vector3d truth(2.5, -1.5, 160.0);  // ForkScenario's pin.
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(tool.sigma[i]);
    // Far below one edge's noise, from some 130 edges.
    EXPECT_LT(*tool.sigma[i], 0.01);
    EXPECT_LT(std::abs(tool.offset[i] - truth[i]), 4.0 * *tool.sigma[i]) << i;
  }
}

// A unit whose latch comes 3 ms late (0.3 mm at 100 mm/s, 30 sigma_edge):
// without the latency the edges do not fit (exit 4, not a result); with
// --estimate-latency the latency and the tool within 4 of their sigmas.
TEST_F(FixedBeamRunTest, EstimatesTheUnitsLatency) {
  const std::string late = Driver("--latency-ms=3 --jitter-ms=0.1");
  EXPECT_EQ(Run(Header("plain.json"), late).exit_code, 4);
  const CommandOutput r = Run(Header("log.json"), late, "--estimate-latency");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  StatusOr<CalibrationResult> result = ReadResultFile(Path("result.json"));
  ASSERT_TRUE(result.ok()) << result.status().message();
  ASSERT_TRUE(result->sensor_latency_ms && result->sensor_latency_sigma_ms);
  EXPECT_LT(std::abs(*result->sensor_latency_ms - 3.0), 4.0 * *result->sensor_latency_sigma_ms);
  const ToolResult& tool = result->tools.front();
  for (int i = 0; i < 3; ++i)
    EXPECT_LT(std::abs(tool.offset[i] - Eigen::Vector3d(2.5, -1.5, 160.0)[i]),
              4.0 * *tool.sigma[i]);
}

// Noise-free, the estimate is the truth (to the solver's tolerance).
TEST_F(FixedBeamRunTest, NoiseFreeRunRecoversTheTruthExactly) {
  const std::string log = Header("log.json");
  const CommandOutput r = Run(log, Driver());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  StatusOr<CalibrationResult> result = ReadResultFile(Path("result.json"));
  ASSERT_TRUE(result.ok()) << result.status().message();
  EXPECT_LT((result->tools.front().offset - Eigen::Vector3d(2.5, -1.5, 160.0)).norm(), 1e-6);
}

// A driver that exits after K answers: exit 1 naming request K + 1, every
// completed pass in the log (a prefix of the uninterrupted run's), and the
// same command completes it to the uninterrupted run's observations.
TEST_F(FixedBeamRunTest, AStoppedRunKeepsEveryPassAndResumesToTheSameSession) {
  const std::string full = Header("full.json");
  ASSERT_EQ(Run(full, Driver()).exit_code, 0);
  const std::vector<Observation> reference = Observations(full);
  ASSERT_EQ(reference.size(), static_cast<size_t>(kPasses));
  for (int k : {0, 1, 2, 9, 20, 36}) {
    SCOPED_TRACE("K = " + std::to_string(k));
    const std::string log = Header("k" + std::to_string(k) + ".json");
    const CommandOutput failed = Run(log, Driver("--fail-after=" + std::to_string(k)));
    ASSERT_EQ(failed.exit_code, 1) << failed.err;
    EXPECT_NE(failed.err.find("request " + std::to_string(k + 1) + " (" +
                              (k == 0 ? "hello" : "pass") + ")"),
              std::string::npos)
        << failed.err;
    EXPECT_NE(failed.err.find("exited with status 3"), std::string::npos) << failed.err;
    const std::vector<Observation> saved = Observations(log);
    EXPECT_EQ(saved.size(), static_cast<size_t>(std::max(k - 1, 0)));
    for (size_t i = 0; i < saved.size(); ++i) EXPECT_EQ(saved[i].id, reference[i].id);
    const CommandOutput resumed = Run(log, Driver());
    ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
    // Only the passes not logged are sent: hello, the rest, bye.
    EXPECT_EQ(RequestsIn(resumed.out), kPasses - static_cast<int>(saved.size()) + 2);
    const std::vector<Observation> done = Observations(log);
    ASSERT_EQ(done.size(), reference.size());
    for (size_t i = 0; i < done.size(); ++i) {
      EXPECT_EQ(done[i].id, reference[i].id);
      ASSERT_EQ(done[i].edges.size(), reference[i].edges.size()) << done[i].id;
      for (size_t j = 0; j < done[i].edges.size(); ++j)
        EXPECT_LT((done[i].edges[j].base_from_flange->translation -
                   reference[i].edges[j].base_from_flange->translation)
                      .norm(),
                  1e-9)
            << done[i].id;
    }
  }
}

// Bad pass answers of every kind: exit 1 naming the request and the field,
// the log a prefix of the uninterrupted run's.
TEST_F(FixedBeamRunTest, BadPassAnswersStopTheRunNamingTheRequestAndTheField) {
  const std::string full = Header("full.json");
  ASSERT_EQ(Run(full, Driver()).exit_code, 0);
  const std::vector<Observation> reference = Observations(full);
  struct Case {
    const char* fault;
    int at;
    const char* expected;
  };
  const Case cases[] = {
      {"exit", 6, "request 6 (pass): driver"},
      {"hang", 6, "request 6 (pass): driver"},
      {"garbage", 6, "request 6 (pass): the answer of"},
      {"refuse", 6, "refused (fault): injected fault"},
      {"missing-field", 6, "edges: missing"},
      {"wrong-type", 6, "edges: expected an array"},
      {"bad-beam", 6, "edges[0].beam: beam 7 does not exist"},
      {"off-path", 6, "edges[0].flange: is 10 mm off the commanded straight path"},
      {"overflow", 6, "not valid JSON"},
      {"huge-number", 6, "edges[0].flange.p"},
      {"quaternion", 6, "edges[0].flange.q_wxyz: norm 1.1 is not 1"},
      {"wrong-count", 6, "transitions on one straight pass: at most 4"},
      {"no-capability", 1, "request 1 (hello)"},
      {"unknown-tool", 1, "is not a tool of the session"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.fault);
    const std::string log = Header(std::string(c.fault) + ".json");
    const bool hangs = std::string(c.fault) == "hang";
    const CommandOutput r =
        Run(log, Driver(std::string("--fault=") + c.fault + " --fault-at=" + std::to_string(c.at)),
            hangs ? "--driver-timeout-s=1" : "--driver-timeout-s=60");
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_NE(r.err.find(c.expected), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("nan"), std::string::npos) << r.err;
    ExpectLoggedPrefix(log, reference);
  }
}

// A driver without `pass` (an actuated sensor's): exit 1 before any move.
TEST_F(FixedBeamRunTest, ADriverWithoutPassIsRefused) {
  const std::string script = Path("driver.sh");
  std::ofstream(script) << "read line\n"
                           "echo '{\"ok\": true, \"flange\": {\"p\": [0, 0, 500], \"q_wxyz\": "
                           "[0, 1, 0, 0]}, \"tool\": null, \"capabilities\": [\"locate\"]}'\n"
                           "read line\necho '{\"ok\": true}'\n";
  const std::string log = Header("log.json");
  const CommandOutput r = Run(log, "exec:sh " + script);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("does not offer \"pass\""), std::string::npos) << r.err;
  EXPECT_TRUE(Observations(log).empty());
}

TEST_F(FixedBeamRunTest, BadLogsAndPlansAreRefusedWithExit2) {
  // No nominal tool offset (and no reference offset).
  const std::string bare = Header("bare.json");
  StatusOr<Session> s = ReadSessionFile(bare);
  ASSERT_TRUE(s.ok());
  s->nominal.reset();
  ASSERT_TRUE(WriteSessionFile(*s, bare).ok());
  CommandOutput r = Run(bare, Driver());
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("nominal.tools.pin: missing"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("tools.pin.offset"), std::string::npos) << r.err;

  // Observations logged without the nominal pose they were laid out for.
  const std::string full = Header("full.json");
  ASSERT_EQ(Run(full, Driver()).exit_code, 0);
  s = ReadSessionFile(full);
  ASSERT_TRUE(s.ok());
  s->nominal->base_from_sensor.reset();
  ASSERT_TRUE(WriteSessionFile(*s, full).ok());
  r = Run(full, Driver());
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("nominal.sensor: missing"), std::string::npos) << r.err;

  // An observation that is not one of the plan's passes.
  const std::string other = Header("other.json");
  ASSERT_EQ(Run(other, Driver("--fail-after=4")).exit_code, 1);
  s = ReadSessionFile(other);
  ASSERT_TRUE(s.ok());
  ASSERT_FALSE(s->observations.empty());
  s->observations.front().id = "p99";
  ASSERT_TRUE(WriteSessionFile(*s, other).ok());
  r = Run(other, Driver());
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("(id \"p99\"): not one of the plan's 36 passes"), std::string::npos)
      << r.err;

  r = Run(Header("speed.json"), Driver(), "--speed-mm-s=0");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  // The planner estimates the tool: not with a reference tool, not without
  // the noise it plans for, not for a target no unit meets.
  const std::string reference = Header("reference.json");
  s = ReadSessionFile(reference);
  ASSERT_TRUE(s.ok());
  s->tools.front().offset = Eigen::Vector3d(2.5, -1.5, 160.0);
  ASSERT_TRUE(WriteSessionFile(*s, reference).ok());
  r = Run(reference, Driver(), "--plan=minimal");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("makes it a reference tool"), std::string::npos) << r.err;
  const std::string silent = Header("silent.json");
  s = ReadSessionFile(silent);
  ASSERT_TRUE(s.ok());
  s->sensor.sigma_edge.reset();
  ASSERT_TRUE(WriteSessionFile(*s, silent).ok());
  r = Run(silent, Driver(), "--plan=minimal");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("sensor.sigma_edge: missing"), std::string::npos) << r.err;
  r = Run(Header("target.json"), Driver(), "--plan=minimal --target-mm=50");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  // None of them moved the robot.
  EXPECT_EQ(RequestsIn(r.out), 0) << r.out;
  EXPECT_EQ(r.exit_code, 2) << r.err;
}

// --plan=minimal: the planner's adaptive run (motions/fixed_beam_run.h) from
// the nominal cell, fewer passes than the pattern's 36, the estimate within 4
// of its sigmas of the truth (as above). Stopped by a driver that exits after
// 6 answers (hello and 5 passes), it keeps what those passes met, and the same
// command resumes: the logged passes are not run again and stay as they
// were, the plan goes on from them.
TEST_F(FixedBeamRunTest, MinimalPlanRunsFewerPassesAndResumes) {
  const std::string log = Header("log.json");
  const std::string jitter = "--jitter-ms=0.1";
  CommandOutput r = Run(log, Driver(jitter + " --fail-after=6"), "--plan=minimal");
  ASSERT_EQ(r.exit_code, 1) << r.err;
  const std::vector<Observation> before = Observations(log);
  // Each of the 5 passes that met a beam (the seed's are aimed at a nominal
  // cell a little off, and one may miss).
  ASSERT_GE(before.size(), 1u);
  ASSERT_LE(before.size(), 5u);
  // The resumed driver draws its noise afresh (seed 3 again): the logged
  // passes must not be asked for again.
  r = Run(log, Driver(jitter), "--plan=minimal");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("reached its target"), std::string::npos) << r.out;
  const std::vector<Observation> after = Observations(log);
  ASSERT_GT(after.size(), before.size());
  EXPECT_LT(after.size(), static_cast<size_t>(kPasses));
  for (size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(after[i].id, before[i].id);
    ASSERT_EQ(after[i].edges.size(), before[i].edges.size());
    for (size_t e = 0; e < before[i].edges.size(); ++e)
      EXPECT_EQ(after[i].edges[e].base_from_flange->translation,
                before[i].edges[e].base_from_flange->translation);
  }
  StatusOr<CalibrationResult> result = ReadResultFile(Path("result.json"));
  ASSERT_TRUE(result.ok()) << result.status().message();
  const ToolResult& tool = result->tools.front();
  for (int i = 0; i < 3; ++i)
    EXPECT_LT(std::abs(tool.offset[i] - Eigen::Vector3d(2.5, -1.5, 160.0)[i]), 4.0 * *tool.sigma[i])
        << i;
}

// A log resumed with another plan, or with the latency planned for where
// it was not: its passes are not the plan's (exit 2 after hello, before any
// pass), instead of counting as run the passes the ids name.
TEST_F(FixedBeamRunTest, AResumeWithAnotherPlanIsRefused) {
  const std::string paper = Header("paper.json");
  ASSERT_EQ(Run(paper, Driver("--fail-after=6")).exit_code, 1);
  CommandOutput r = Run(paper, Driver(), "--plan=minimal");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("not the pass p1 of this plan"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.find("\"op\":\"pass\""), std::string::npos) << r.out;
  const std::string minimal = Header("minimal.json");
  ASSERT_EQ(Run(minimal, Driver("--fail-after=6"), "--plan=minimal").exit_code, 1);
  r = Run(minimal, Driver(), "--plan=minimal --estimate-latency");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("resume a run with the --plan"), std::string::npos) << r.err;
}

// A reference tool (tools.pin.offset, no nominal): the passes are aimed with
// its offset and the estimate holds it fixed.
TEST_F(FixedBeamRunTest, AReferenceToolAimsThePassesAndIsHeldFixed) {
  const std::string log = Header("log.json");
  StatusOr<Session> s = ReadSessionFile(log);
  ASSERT_TRUE(s.ok());
  s->nominal.reset();
  s->tools.front().offset = Eigen::Vector3d(2.5, -1.5, 160.0);
  ASSERT_TRUE(WriteSessionFile(*s, log).ok());
  const CommandOutput r = Run(log, Driver());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  StatusOr<CalibrationResult> result = ReadResultFile(Path("result.json"));
  ASSERT_TRUE(result.ok());
  EXPECT_TRUE(result->tools.front().reference);
}

// A random fork turned 44.8 deg about z from {B} (seed 9; the 90 deg fork
// repeats every 90 deg): the passes laid out along {B}'s axes meet one beam
// almost along it, never through it; the run says so (and the estimate
// cannot determine the frame, exit 3). With the fork's orientation in
// nominal.sensor the same cell runs.
TEST_F(FixedBeamRunTest, AForkTurnedFarFromTheNominalIsNamedAndANominalPoseFixesIt) {
  const std::string driver =
      "exec:" + kBin + " sim-driver --device=fixed-beam --scenario=random --seed=9";
  const std::string log = Path("turned.json");
  ASSERT_EQ(RunBeamcal("sim-driver --device=fixed-beam --scenario=random --seed=9 --header=" + log)
                .exit_code,
            0);
  const CommandOutput turned = Run(log, driver);
  EXPECT_EQ(turned.exit_code, 3) << turned.err;
  EXPECT_NE(turned.err.find("warning: no pass went through beam(s)"), std::string::npos)
      << turned.err;
  // A fresh log with the orientation known (here the truth's rotation; the
  // position from the jog, as the first start took it: the fork's centre is
  // the origin of its {S}, so the position does not depend on the rotation).
  const std::string known = Path("known.json");
  ASSERT_EQ(
      RunBeamcal("sim-driver --device=fixed-beam --scenario=random --seed=9 --header=" + known)
          .exit_code,
      0);
  StatusOr<Session> s = ReadSessionFile(known);
  StatusOr<Session> first = ReadSessionFile(log);
  ASSERT_TRUE(s.ok() && first.ok());
  Pose nominal = *first->nominal->base_from_sensor;
  nominal.rotation = s->truth->base_from_sensor.rotation;
  s->nominal->base_from_sensor = nominal;
  ASSERT_TRUE(WriteSessionFile(*s, known).ok());
  const CommandOutput r = Run(known, driver);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
}

// --- The pass answer's reader, on hand-made lines --------------------------

// Two beams along x and y of {S} = {B}; the pass along x of {B} from
// (-20, 0, 100) to (20, 0, 100), flange pointing down, at 100 mm/s: its
// tolerance off the segment is 0.5 + 0.01 * 100 = 1.5 mm.
class ReadPassedTest : public ::testing::Test {
 protected:
  ReadPassedTest() {
    sensor_.beams_deg.clear();
    sensor_.has_travel = false;
    BeamLine a, b;
    a.direction = Eigen::Vector3d::UnitX();
    b.direction = Eigen::Vector3d::UnitY();
    sensor_.beams = {a, b};
    ctx_.file = "request 12 (pass)";
  }

  Status Read(const std::string& edges, std::vector<Edge>* out) {
    const json::Json v = json::Json::parse("{\"ok\": true, \"edges\": [" + edges + "]}");
    return protocol::ReadPassed(v, sensor_, from_, to_, 100.0, ctx_, out);
  }

  static std::string EdgeText(int beam, bool blocked, const std::string& p,
                              const std::string& q = "[0, 1, 0, 0]",
                              const std::string& velocity = "[100, 0, 0]") {
    return "{\"beam\": " + std::to_string(beam) + ", \"blocked\": " + (blocked ? "true" : "false") +
           ", \"flange\": {\"p\": " + p + ", \"q_wxyz\": " + q +
           "}, \"flange_velocity\": " + velocity + "}";
  }

  SensorSpec sensor_;
  json::Context ctx_;
  const Eigen::Quaterniond down_{0.0, 1.0, 0.0, 0.0};
  const Pose from_{down_, Eigen::Vector3d(-20.0, 0.0, 100.0)};
  const Pose to_{down_, Eigen::Vector3d(20.0, 0.0, 100.0)};
};

TEST_F(ReadPassedTest, ReadsAnAnswerOnThePath) {
  std::vector<Edge> edges;
  const Status s =
      Read(EdgeText(1, true, "[-2, 0, 100]") + "," + EdgeText(1, false, "[2, 0.3, 100]") + "," +
               // 1.4 mm past the end: a late latch at 100 mm/s.
               EdgeText(0, false, "[21.4, 0, 100]"),
           &edges);
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_EQ(edges.size(), 3u);
  EXPECT_EQ(edges[0].beam, 1);
  EXPECT_TRUE(edges[0].blocked);
  EXPECT_FALSE(edges[1].blocked);
  EXPECT_EQ(edges[1].base_from_flange->translation, Eigen::Vector3d(2.0, 0.3, 100.0));
  EXPECT_EQ(*edges[2].flange_velocity, Eigen::Vector3d(100.0, 0.0, 0.0));
  // A pass that starts blocked: beam 0 only clears. A latch in the move's
  // acceleration (10 mm/s, 2 deg off the path). Without a velocity: the
  // commanded one.
  ASSERT_TRUE(Read(EdgeText(0, false, "[0, 0, 100]", "[0, 1, 0, 0]", "[9.994, 0.349, 0]") + "," +
                       "{\"beam\": 1, \"blocked\": true, \"flange\": {\"p\": [1, 0, 100], "
                       "\"q_wxyz\": [0, 1, 0, 0]}}",
                   &edges)
                  .ok());
  EXPECT_EQ(*edges[1].flange_velocity, Eigen::Vector3d(100.0, 0.0, 0.0));
  // No edges: a pass that met no beam.
  EXPECT_TRUE(Read("", &edges).ok());
  EXPECT_TRUE(edges.empty());
}

TEST_F(ReadPassedTest, RefusesWhatNoPassGives) {
  std::vector<Edge> edges;
  auto message = [&](const std::string& text) { return Read(text, &edges).message(); };
  // 1.6 mm beside the path (at most 1.5).
  EXPECT_EQ(message(EdgeText(0, true, "[0, 1.6, 100]")),
            "request 12 (pass): edges[0].flange: is 1.6 mm off the commanded straight path (at "
            "most 1.5 mm at 100 mm/s)");
  // 1.6 mm past the end.
  EXPECT_NE(message(EdgeText(0, true, "[21.6, 0, 100]")).find("is 1.6 mm off"), std::string::npos);
  // Turned by 0.1 deg about z: [cos 0.05 deg, 0, 0, sin 0.05 deg] * down.
  const double h = 0.05 * kDegToRad;
  const Eigen::Quaterniond turned = Eigen::Quaterniond(std::cos(h), 0.0, 0.0, std::sin(h)) * down_;
  const std::string q = json::Json::array({turned.w(), turned.x(), turned.y(), turned.z()}).dump();
  EXPECT_NE(message(EdgeText(0, true, "[0, 0, 100]", q))
                .find("request 12 (pass): edges[0].flange: turned 0.1"),
            std::string::npos);
  // One beam blocked twice.
  EXPECT_EQ(message(EdgeText(0, true, "[0, 0, 100]") + "," + EdgeText(0, true, "[1, 0, 100]")),
            "request 12 (pass): edges[1].blocked: beam 0 became blocked twice in a row");
  // Blocked again after it cleared, and cleared twice: a convex tool on a
  // straight pass blocks a beam over one stretch.
  for (const std::string& again :
       {EdgeText(0, false, "[0, 0, 100]") + "," + EdgeText(0, true, "[1, 0, 100]"),
        EdgeText(0, true, "[0, 0, 100]") + "," + EdgeText(0, false, "[1, 0, 100]") + "," +
            EdgeText(0, true, "[2, 0, 100]")})
    EXPECT_NE(message(again).find("blocked: beam 0 was cleared earlier on this pass"),
              std::string::npos)
        << message(again);
  // Velocities that are not this pass's: backwards, sideways, too slow.
  for (const char* velocity : {"[-100, 0, 0]", "[0, 100, 0]", "[1, 0, 0]"})
    EXPECT_NE(message(EdgeText(0, true, "[0, 0, 100]", "[0, 1, 0, 0]", velocity))
                  .find("edges[0].flange_velocity: "),
              std::string::npos)
        << velocity;
  // Five transitions of two beams.
  std::string five;
  for (int i = 0; i < 5; ++i) five += (i ? "," : "") + EdgeText(i % 2, i < 2, "[0, 0, 100]");
  EXPECT_NE(message(five).find("edges: 5 transitions on one straight pass: at most 4"),
            std::string::npos);
  // No latched flange; a beam the sensor lacks; a wrong type.
  EXPECT_NE(message("{\"beam\": 0, \"blocked\": true}").find("edges[0].flange: missing"),
            std::string::npos);
  EXPECT_NE(message(EdgeText(2, true, "[0, 0, 100]")).find("edges[0].beam: beam 2 does not exist"),
            std::string::npos);
  EXPECT_NE(message("{\"beam\": 0, \"blocked\": \"yes\"}").find("edges[0].blocked"),
            std::string::npos);
  // A velocity no robot has.
  EXPECT_NE(message("{\"beam\": 0, \"blocked\": true, \"flange\": {\"p\": [0, 0, 100], "
                    "\"q_wxyz\": [0, 1, 0, 0]}, \"flange_velocity\": [1e6, 0, 0]}")
                .find("edges[0].flange_velocity"),
            std::string::npos);
}

TEST(PassProtocolTest, RequestAndHelloRoundTrip) {
  const Pose from(Eigen::Quaterniond(0.0, 1.0, 0.0, 0.0), Eigen::Vector3d(1.0, 2.0, 3.0));
  const Pose to(from.rotation, Eigen::Vector3d(4.0, 2.0, 3.0));
  protocol::Request r;
  const SensorSpec sensor;
  ASSERT_TRUE(protocol::ReadRequest(protocol::PassRequest(from, to, 80.0), sensor,
                                    json::Context("request 2"), &r)
                  .ok());
  EXPECT_EQ(r.op, "pass");
  EXPECT_EQ(r.pass_from.translation, from.translation);
  EXPECT_EQ(r.pass_to.translation, to.translation);
  EXPECT_EQ(r.speed_mm_s, 80.0);
  json::Json bad = protocol::PassRequest(from, to, 80.0);
  bad["speed"] = 0;
  EXPECT_NE(
      protocol::ReadRequest(bad, sensor, json::Context("request 2"), &r).message().find("speed"),
      std::string::npos);
  // A hello offering pass alone is a fixed-beam unit's.
  protocol::Hello hello;
  hello.flange = from;
  hello.pass = true;
  protocol::Hello read;
  ASSERT_TRUE(
      protocol::ReadHello(protocol::HelloAnswer(hello), {}, json::Context("request 1"), &read)
          .ok());
  EXPECT_TRUE(read.pass);
  EXPECT_FALSE(read.locate || read.scan);
}

}  // namespace
}  // namespace beamcal
