// beamcal run end to end against beamcal sim-driver (exec and TCP), with the
// simulated cell's faults: the same session as `simulate`, resumption after a
// driver that dies, bad answers of every kind refused naming the request,
// nothing lost, and a scan-only driver located by beamcal's own routine.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <regex>
#include <string>
#include <thread>

#include "core/result_io.h"
#include "core/session_io.h"
#include "tests/run_util.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

const std::string kBin = BEAMCAL_BIN_PATH;

// The sim-driver of the paper scenario, seed 3, with `extra` flags.
std::string Driver(const std::string& extra = "", const std::string& scenario = "paper",
                   int seed = 3) {
  return "exec:" + kBin + " sim-driver --scenario=" + scenario + " --seed=" + std::to_string(seed) +
         (extra.empty() ? "" : " " + extra);
}

class RunTest : public RunLogTest {
 protected:
  // A fresh run log: the cell header sim-driver writes.
  std::string Header(const std::string& name, const std::string& scenario = "paper", int seed = 3,
                     const std::string& extra = "") {
    const std::string log = Path(name);
    const CommandOutput r =
        RunBeamcal("sim-driver --scenario=" + scenario + " --seed=" + std::to_string(seed) + " " +
                   extra + " --header=" + log);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return log;
  }
};

TEST_F(RunTest, WritesTheSessionOfSimulateOverExecAndTcp) {
  for (const std::string plan : {"paper", "minimal"}) {
    const std::string simulated = Path("simulated-" + plan + ".json");
    ASSERT_EQ(
        RunBeamcal("simulate --scenario=paper --seed=3 --plan=" + plan + " --out=" + simulated)
            .exit_code,
        0);
    const std::string log = Header("exec-" + plan + ".json");
    const CommandOutput r = Run(log, Driver(), "--plan=" + plan);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    // Observation for observation, to the last digit: the same file.
    EXPECT_EQ(ReadAll(log), ReadAll(simulated)) << plan;
    EXPECT_NE(r.out.find("-> 1 {\"op\":\"hello\""), std::string::npos);
    EXPECT_NE(r.out.find("predicted p95 |dt| now"), std::string::npos);
    EXPECT_TRUE(ReadResultFile(Path("result.json")).ok());
  }
  // --out=-: the result alone on stdout, the transcript and summary on stderr.
  const std::string log_to_stdout = Header("exec-stdout.json");
  const CommandOutput to_stdout = RunBeamcal("run --session=" + log_to_stdout +
                                             " '--driver=" + Driver() + "' --plan=minimal --out=-");
  ASSERT_EQ(to_stdout.exit_code, 0) << to_stdout.err;
  EXPECT_TRUE(ParseResult(to_stdout.out, "stdout").ok()) << to_stdout.out.substr(0, 200);
  EXPECT_NE(to_stdout.err.find("-> 1 {\"op\":\"hello\""), std::string::npos);
  // TCP on loopback: the driver listens (port 0: it picks one and says which).
  const std::string log = Header("tcp.json");
  const std::string port_file = Path("port.txt");
  ASSERT_EQ(std::system((kBin + " sim-driver --scenario=paper --seed=3 --listen=127.0.0.1:0 2>" +
                         port_file + " &")
                            .c_str()),
            0);
  std::smatch port;
  std::string text;
  for (int i = 0; i < 500 && !std::regex_search(text, port, std::regex("127\\.0\\.0\\.1:(\\d+)"));
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    text = ReadAll(port_file);
  }
  ASSERT_TRUE(port.size() == 2) << text;
  const CommandOutput r = Run(log, "tcp:127.0.0.1:" + port[1].str(), "--plan=paper");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(ReadAll(log), ReadAll(Path("simulated-paper.json")));
}

// A driver that exits after K answers, for every K of a paper run: exit 1
// naming request K + 1, a valid log holding what was completed (a prefix of
// the uninterrupted run's observations: every completed locate, nothing
// else), and the same command without the fault completes the run.
TEST_F(RunTest, ADriverThatExitsAtAnyRequestLosesNothingAndTheRunResumes) {
  const std::string full = Header("full.json", "paper", 3, "--sigma-edge=0");
  const CommandOutput complete = Run(full, Driver("--sigma-edge=0"));
  ASSERT_EQ(complete.exit_code, 0) << complete.err;
  const std::vector<Observation> reference = Observations(full);
  const int requests = RequestsIn(complete.out);
  ASSERT_GT(requests, 50);
  // Every K in CI would take minutes; every third here, and every K in
  // run_accuracy_test. The last request is bye: a driver gone by then
  // loses nothing and the run succeeds.
  for (int k = 0; k < requests - 1; k += 3) {
    const std::string log = Header("k" + std::to_string(k) + ".json", "paper", 3, "--sigma-edge=0");
    const CommandOutput failed =
        Run(log, Driver("--sigma-edge=0 --fail-after=" + std::to_string(k)));
    ASSERT_EQ(failed.exit_code, 1) << "K = " << k << ": " << failed.err;
    EXPECT_NE(failed.err.find("request " + std::to_string(k + 1) + " ("), std::string::npos)
        << failed.err;
    EXPECT_NE(failed.err.find("exited with status 3"), std::string::npos) << failed.err;
    const std::vector<Observation> saved = Observations(log);
    ASSERT_LE(saved.size(), reference.size());
    for (size_t i = 0; i < saved.size(); ++i) {
      EXPECT_EQ(saved[i].id, reference[i].id);
      EXPECT_EQ(saved[i].base_from_flange.translation, reference[i].base_from_flange.translation);
    }
    const CommandOutput resumed = Run(log, Driver("--sigma-edge=0"));
    ASSERT_EQ(resumed.exit_code, 0) << "K = " << k << ": " << resumed.err;
    const std::vector<Observation> done = Observations(log);
    ASSERT_EQ(done.size(), reference.size()) << "K = " << k;
    // Noise-free, a resumed run is the uninterrupted one: the same poses and
    // TCPs up to the locate routine's rounding (1e-6 mm, see locate_test).
    for (size_t i = 0; i < done.size(); ++i) {
      EXPECT_EQ(done[i].id, reference[i].id);
      EXPECT_LT(
          (done[i].base_from_flange.translation - reference[i].base_from_flange.translation).norm(),
          1e-6)
          << "K = " << k << ", " << done[i].id;
      EXPECT_LT((*done[i].tcp_in_sensor - *reference[i].tcp_in_sensor).norm(), 1e-6);
    }
  }
}

// Bad answers of every kind: exit 1, the message names the request, the log
// is valid and holds only observations of the uninterrupted run.
TEST_F(RunTest, BadAnswersStopTheRunNamingTheRequestAndLoseNothing) {
  const std::string full = Header("full.json");
  ASSERT_EQ(Run(full, Driver()).exit_code, 0);
  const std::vector<Observation> reference = Observations(full);
  struct Case {
    const char* fault;
    int at;                // From this request on.
    const char* driver;    // Extra driver flags.
    const char* expected;  // In the message.
  };
  const Case cases[] = {
      {"exit", 9, "", "exited with status 3"},
      {"close", 9, "exec", "closed its output"},
      {"hang", 9, "", "did not answer within 1 s"},
      {"garbage", 9, "", "not valid JSON"},
      {"not-object", 9, "", "expected an object"},
      {"no-ok", 9, "", "ok: missing"},
      {"ok-not-bool", 9, "", "ok: expected true or false"},
      {"refuse", 9, "", "refused (fault): injected fault"},
      {"overflow", 9, "", "not valid JSON"},
      {"huge-number", 9, "", "out of range"},
      {"quaternion", 9, "", "flange.q_wxyz: norm 1.1 is not 1"},
      {"quaternion", 1, "", "flange.q_wxyz: norm 1.1 is not 1"},
      {"tcp-outside", 9, "", "tcp_S: "},
      {"missing-field", 9, "", ": missing"},
      {"wrong-type", 9, "", "expected"},
      {"bad-beam", 9, "", "beam 7 does not exist"},
      {"axes-outside", 9, "", "axes.x: 1000 is outside the travel"},
      {"wrong-count", 9, "", "tcp_S: expected 3 numbers, got 2"},
      {"wrong-count", 9, "--capabilities=scan", "blocked: has 1 states"},
      {"reached-off", 9, "", "from the commanded one"},
      {"off-path", 9, "--capabilities=scan", "not on the scanned path"},
      {"bad-beam", 9, "--capabilities=scan", "beam 7 does not exist"},
      {"unknown-tool", 1, "", "is not a tool of the session"},
      {"no-capability", 1, "", "offers neither"},
      {"huge-line", 9, "", "longer than 16 MB"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(std::string(c.fault) + " " + c.driver);
    const std::string log = Header(std::string(c.fault) + ".json");
    const std::string flags =
        std::string(c.driver) + " --fault=" + c.fault + " --fault-at=" + std::to_string(c.at);
    // "exec" in place of flags: the shell execs the driver, so that its
    // closed output is the pipe's end (a shell waiting for it holds it open).
    const std::string driver =
        std::string(c.driver) == "exec"
            ? "exec:exec " + kBin + " sim-driver --scenario=paper --seed=3 --fault=" + c.fault +
                  " --fault-at=" + std::to_string(c.at)
            : Driver(flags);
    // A short timeout where it is what the case tests (hang); elsewhere one
    // that a loaded or sanitized machine meets (a 16 MB line takes seconds).
    const bool hangs = std::string(c.fault) == "hang";
    const CommandOutput r =
        Run(log, driver, hangs ? "--driver-timeout-s=1" : "--driver-timeout-s=60");
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_TRUE(std::regex_search(r.err, std::regex("request \\d+ \\((hello|move|axes|locate|"
                                                    "scan|beams|mount)\\)")))
        << r.err;
    EXPECT_NE(r.err.find(c.expected), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("nan"), std::string::npos) << r.err;
    ExpectLoggedPrefix(log, reference);
  }
}

// A driver offering only `scan` is located by beamcal's routine over axes,
// scan and beams: noise-free, the same TCPs as the driver's own locate.
TEST_F(RunTest, AScanOnlyDriverIsLocatedByBeamcal) {
  const std::string with_locate = Header("locate.json", "random", 5, "--sigma-edge=0");
  const std::string scan_only = Header("scan.json", "random", 5, "--sigma-edge=0");
  ASSERT_EQ(Run(with_locate, Driver("--sigma-edge=0 --capabilities=locate", "random", 5)).exit_code,
            0);
  const CommandOutput r = Run(scan_only, Driver("--sigma-edge=0 --capabilities=scan", "random", 5));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("{\"op\":\"scan\""), std::string::npos);
  EXPECT_EQ(r.out.find("{\"op\":\"locate\""), std::string::npos);
  const std::vector<Observation> a = Observations(with_locate), b = Observations(scan_only);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 10u);
  for (size_t i = 0; i < a.size(); ++i)
    EXPECT_LT((*a[i].tcp_in_sensor - *b[i].tcp_in_sensor).cwiseAbs().maxCoeff(), 1e-9) << a[i].id;
}

// SIGINT finishes the current request, saves, exits 1; the same command
// resumes to the uninterrupted session.
TEST_F(RunTest, SigintStopsAfterTheCurrentRequestAndTheRunResumes) {
  const std::string reference = Path("reference.json");
  ASSERT_EQ(RunBeamcal("simulate --scenario=paper --seed=3 --plan=paper --sigma-edge=0 --out=" +
                       reference)
                .exit_code,
            0);
  const std::string log = Header("log.json", "paper", 3, "--sigma-edge=0");
  const std::string pid_file = Path("pid"), err_file = Path("err");
  const std::string command = kBin + " run --session=" + log +
                              " '--driver=" + Driver("--sigma-edge=0") +
                              "' --out=" + Path("r.json") + " >/dev/null 2>" + err_file +
                              " & echo $! >" + pid_file + "; wait $!; echo $? >" + Path("rc");
  std::thread runner([&] { std::system(command.c_str()); });
  pid_t pid = 0;
  for (int i = 0; i < 500 && pid == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    const std::string text = ReadAll(pid_file);
    if (!text.empty()) pid = std::stoi(text);
  }
  ASSERT_GT(pid, 0);
  // Once a few locates are saved.
  for (int i = 0; i < 2000; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    StatusOr<Session> s = ReadSessionFile(log);
    if (s.ok() && s->observations.size() >= 3) break;
  }
  ::kill(pid, SIGINT);
  runner.join();
  const int rc = std::stoi(ReadAll(Path("rc")));
  if (rc == 0) GTEST_SKIP() << "the run finished before the signal";
  EXPECT_EQ(rc, 1) << ReadAll(err_file);
  EXPECT_NE(ReadAll(err_file).find("stopped by"), std::string::npos) << ReadAll(err_file);
  EXPECT_FALSE(Observations(log).empty());
  ASSERT_EQ(Run(log, Driver("--sigma-edge=0")).exit_code, 0);
  EXPECT_EQ(Observations(log).size(), Observations(reference).size());
}

TEST_F(RunTest, BadFlagsAndHeadersAreRefusedBeforeTheDriverStarts) {
  const std::string log = Header("log.json");
  EXPECT_EQ(Run(log, "serial:/dev/ttyS0").exit_code, 2);
  EXPECT_EQ(Run(log, Driver(), "--driver-timeout-s=0").exit_code, 2);
  EXPECT_EQ(Run(log, Driver(), "--plan=fastest").exit_code, 2);
  EXPECT_EQ(RunBeamcal("run --session=" + log + " '--driver=" + Driver() + "'").exit_code, 2);
  // A log of another cell: the logged observations are not this plan's.
  const std::string other = Header("other.json");
  ASSERT_EQ(Run(other, Driver("", "paper", 4), "--plan=minimal").exit_code, 0);
  const CommandOutput r = Run(other, Driver(), "--plan=paper");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("logged observation"), std::string::npos) << r.err;
}

// The Python example (examples/beamcal_driver.py) with its stand-in cell,
// which hands each request to sim-driver: the protocol side a user adapts
// gives the session of simulate, and for a fixed-beam unit the log of
// sim-driver --device=fixed-beam itself.
TEST_F(RunTest, ThePythonExampleDriverRunsTheSimulatedCell) {
  if (std::system("python3 -c 'import json' >/dev/null 2>&1") != 0) GTEST_SKIP() << "no python3";
  const std::string example = TestDataDir() + "/../../examples/beamcal_driver.py";
  const std::string simulated = Path("simulated.json");
  ASSERT_EQ(
      RunBeamcal("simulate --scenario=paper --seed=3 --plan=paper --out=" + simulated).exit_code,
      0);
  const std::string log = Header("python.json");
  const CommandOutput r = Run(log, "exec:python3 " + example + " --simulate=\"" + kBin +
                                       " sim-driver --scenario=paper --seed=3\"");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(ReadAll(log), ReadAll(simulated));
  // A fixed-beam unit through it: the passes of sim-driver's fork unit,
  // the log as with sim-driver itself.
  const std::string direct = Path("fork_direct.json"), through = Path("fork_python.json");
  const std::string fork = kBin + " sim-driver --device=fixed-beam --seed=3 --jitter-ms=0.1";
  ASSERT_EQ(RunBeamcal("sim-driver --device=fixed-beam --seed=3 --header=" + direct).exit_code, 0);
  ASSERT_EQ(RunBeamcal("sim-driver --device=fixed-beam --seed=3 --header=" + through).exit_code, 0);
  ASSERT_EQ(Run(direct, "exec:" + fork).exit_code, 0);
  const CommandOutput passed =
      Run(through, "exec:python3 " + example + " --simulate=\"" + fork + "\"");
  ASSERT_EQ(passed.exit_code, 0) << passed.err;
  EXPECT_EQ(ReadAll(through), ReadAll(direct));
  // Unadapted, it refuses with its own message, named by beamcal.
  const CommandOutput unadapted = Run(Header("unadapted.json"), "exec:python3 " + example);
  EXPECT_EQ(unadapted.exit_code, 1);
  EXPECT_NE(unadapted.err.find("request 1 (hello)"), std::string::npos) << unadapted.err;
  EXPECT_NE(unadapted.err.find("not written yet"), std::string::npos) << unadapted.err;
}

}  // namespace
}  // namespace beamcal
