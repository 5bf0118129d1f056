// beamcal run --plan=check end to end against beamcal sim-driver, in the
// manner of run_test: the session of `simulate --plan=check`, an unchanged
// cell ok, a moved tool or sensor changed (exit 5) and told apart, a driver
// that dies at any request losing nothing and the check resuming, bad answers
// refused naming the request, and the checks before the driver starts.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>

#include "core/result_io.h"
#include "core/session_io.h"
#include "tests/check_util.h"
#include "tests/run_util.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

const std::string kBin = BEAMCAL_BIN_PATH;

// The cell of the checks: the paper scenario with seed 11 (another noise
// than the calibration's seed 3), with `extra` flags (shifts, faults).
std::string Driver(const std::string& extra = "") {
  return "exec:" + kBin + " sim-driver --scenario=paper --seed=11" +
         (extra.empty() ? "" : " " + extra);
}

class RunCheckTest : public CalibratedCellTest {
 protected:
  // A fresh run log: the header of the cell as sim-driver makes it.
  static std::string Header(const std::string& name, const std::string& cell = "") {
    const std::string log = Path(name);
    const CommandOutput r =
        RunBeamcal("sim-driver --scenario=paper --seed=11 " + cell + " --header=" + log);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return log;
  }

  static CommandOutput Check(const std::string& log, const std::string& driver,
                             const std::string& report, const std::string& extra = "",
                             const std::string& calibration = "cal.json") {
    return RunBeamcal("run --plan=check --calibration=" + Path(calibration) +
                      " --tolerance-mm=0.2 --session=" + log + " '--driver=" + driver +
                      "' --out=" + Path(report) + " " + extra);
  }

  static Json Report(const std::string& name) { return Json::parse(ReadAll(Path(name))); }
};

TEST_F(RunCheckTest, AnUnchangedCellIsOkWithTheSessionOfSimulate) {
  const std::string simulated = Path("simulated.json");
  ASSERT_EQ(RunBeamcal("simulate --plan=check --scenario=paper --seed=11 --calibration=" +
                       Path("cal.json") + " --out=" + simulated)
                .exit_code,
            0);
  const std::string log = Header("same.json");
  const CommandOutput r = Check(log, Driver(), "same_r.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Observation for observation, to the last digit: the same file.
  EXPECT_EQ(ReadAll(log), ReadAll(simulated));
  EXPECT_NE(r.out.find("check plan for \"torch\": 3 robot poses"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("mm from where the calibration puts it"), std::string::npos) << r.out;
  const Json report = Report("same_r.json");
  EXPECT_EQ(report["format"], "beamcal-check");
  EXPECT_EQ(report["calibration"]["file"], "cal.json");
  EXPECT_EQ(report["session"]["file"], "same.json");
  EXPECT_EQ(report["verdict"], "ok");
  EXPECT_EQ(report["tools"]["torch"]["verdict"], "unchanged");
  EXPECT_EQ(report["sensor"]["verdict"], "unchanged");
  // And `beamcal check` on the log says the same.
  const CommandOutput offline =
      RunBeamcal("check --calibration=" + Path("cal.json") + " --session=" + log +
                 " --tolerance-mm=0.2 --out=" + Path("offline_r.json"));
  ASSERT_EQ(offline.exit_code, 0) << offline.err;
  EXPECT_EQ(Report("offline_r.json")["tools"], report["tools"]);
}

// A 0.3 mm tool shift: exit 5, the tool's (the sensor unchanged); within a
// wider tolerance `changed` and exit 0; --update then a check of the same
// tool is ok.
TEST_F(RunCheckTest, AToolShiftIsChangedAndTheTools) {
  const std::string crash = "--tool-shift=0.3,0,0";
  const CommandOutput r = Check(Header("tool.json", crash), Driver(crash), "tool_r.json",
                                "--update=" + Path("updated.json"));
  ASSERT_EQ(r.exit_code, 5) << r.err;
  EXPECT_NE(r.out.find("the tool \"torch\" moved"), std::string::npos) << r.out;
  const Json report = Report("tool_r.json");  // Written for exit 5.
  EXPECT_EQ(report["verdict"], "out-of-tolerance");
  const Json& torch = report["tools"]["torch"];
  EXPECT_EQ(torch["verdict"], "out-of-tolerance");
  EXPECT_EQ(report["sensor"]["verdict"], "unchanged");
  // Located sigma 0.0035/0.0035/0.0071 mm on 3 locates with the stored
  // calibration's error (shift sigma about 0.007 mm): 0.03 mm is 4 sigma.
  const Eigen::Vector3d expected(0.3, 0.0, 0.0);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(torch["shift_mm"][k].get<double>(), expected[k], 0.03) << k;
  ASSERT_TRUE(ReadResultFile(Path("updated.json")).ok());

  const CommandOutput wide =
      Check(Header("tool_wide.json", crash), Driver(crash), "wide_r.json", "--tolerance-mm=0.5");
  ASSERT_EQ(wide.exit_code, 0) << wide.err;
  EXPECT_EQ(Report("wide_r.json")["tools"]["torch"]["verdict"], "changed");
  EXPECT_EQ(Report("wide_r.json")["verdict"], "ok");

  const CommandOutput again = Check(Header("again.json", crash), Driver(crash + " --seed=12"),
                                    "again_r.json", "", "updated.json");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(Report("again_r.json")["tools"]["torch"]["verdict"], "unchanged");
}

TEST_F(RunCheckTest, ASensorShiftIsTheSensors) {
  const std::string moved = "--sensor-shift=0,0.3,0";
  const CommandOutput r = Check(Header("sensor.json", moved), Driver(moved), "sensor_r.json");
  ASSERT_EQ(r.exit_code, 5) << r.err;
  const Json report = Report("sensor_r.json");
  EXPECT_EQ(report["verdict"], "sensor-moved");
  EXPECT_EQ(report["sensor"]["verdict"], "moved");
  EXPECT_EQ(report["tools"]["torch"]["verdict"], "unchanged");
  EXPECT_NEAR(report["sensor"]["shift_p_mm"][1].get<double>(), 0.3, 0.03);
}

// A driver that exits after K answers, for every K of a check run: exit 1
// naming request K + 1, no report, a log holding a prefix of the
// uninterrupted run's observations; the same command completes it to the
// same observations (noise-free: to the locate's rounding) and report.
TEST_F(RunCheckTest, ADriverThatExitsAtAnyRequestLosesNothingAndTheCheckResumes) {
  const std::string cell = "--sigma-edge=0 --tool-shift=0.3,0,0";
  const std::string full = Header("full.json", cell);
  const CommandOutput complete = Check(full, Driver(cell), "full_r.json");
  ASSERT_EQ(complete.exit_code, 5) << complete.err;
  const std::vector<Observation> reference = Observations(full);
  const Json reference_report = Report("full_r.json");
  const int requests = RequestsIn(complete.out);
  ASSERT_GE(requests, 10);
  // The last request is bye: a driver gone by then loses nothing.
  for (int k = 0; k < requests - 1; ++k) {
    SCOPED_TRACE("K = " + std::to_string(k));
    const std::string log = Header("k" + std::to_string(k) + ".json", cell);
    const std::string report = "k" + std::to_string(k) + "_r.json";
    const CommandOutput failed =
        Check(log, Driver(cell + " --fail-after=" + std::to_string(k)), report);
    ASSERT_EQ(failed.exit_code, 1) << failed.err;
    EXPECT_NE(failed.err.find("request " + std::to_string(k + 1) + " ("), std::string::npos)
        << failed.err;
    // After hello: the run's message, saying what the log holds.
    if (k > 0) {
      EXPECT_NE(failed.err.find("the check plan stopped after"), std::string::npos) << failed.err;
    }
    EXPECT_FALSE(fs::exists(Path(report)));
    const std::vector<Observation> saved = Observations(log);
    ASSERT_LE(saved.size(), reference.size());
    for (size_t i = 0; i < saved.size(); ++i) {
      EXPECT_EQ(saved[i].id, reference[i].id);
      EXPECT_EQ(saved[i].base_from_flange.translation, reference[i].base_from_flange.translation);
    }
    const CommandOutput resumed = Check(log, Driver(cell), report);
    ASSERT_EQ(resumed.exit_code, 5) << resumed.err;
    if (!saved.empty()) {
      EXPECT_NE(resumed.out.find("resuming the check plan"), std::string::npos) << resumed.out;
    }
    const std::vector<Observation> done = Observations(log);
    ASSERT_EQ(done.size(), reference.size());
    for (size_t i = 0; i < done.size(); ++i) {
      EXPECT_EQ(done[i].id, reference[i].id);
      EXPECT_LT((*done[i].tcp_in_sensor - *reference[i].tcp_in_sensor).norm(), 1e-6) << done[i].id;
    }
    const Json r = Report(report);
    EXPECT_EQ(r["verdict"], reference_report["verdict"]);
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(r["tools"]["torch"]["shift_mm"][c].get<double>(),
                  reference_report["tools"]["torch"]["shift_mm"][c].get<double>(), 1e-6);
  }
}

// Bad answers at the check's requests: exit 1 naming the request, no report,
// the log a prefix of the uninterrupted run's.
TEST_F(RunCheckTest, BadAnswersStopTheCheckNamingTheRequest) {
  const std::string full = Header("bad_full.json");
  ASSERT_EQ(Check(full, Driver(), "bad_full_r.json").exit_code, 0);
  const std::vector<Observation> reference = Observations(full);
  struct Case {
    const char* fault;
    int at;
    const char* expected;
  };
  // Request 1 is hello, then per target two sensor moves (one before the
  // first), a robot move and a locate: 5 is the second target's first.
  const Case cases[] = {
      {"exit", 5, "exited with status 3"},
      {"hang", 5, "did not answer within 1 s"},
      {"garbage", 5, "not valid JSON"},
      {"refuse", 5, "refused (fault): injected fault"},
      {"quaternion", 5, "flange.q_wxyz: norm 1.1 is not 1"},
      {"reached-off", 5, "from the commanded one"},
      {"tcp-outside", 5, "tcp_S: "},
      {"axes-outside", 5, "axes.x: 1000 is outside the travel"},
      {"missing-field", 5, ": missing"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.fault);
    const std::string log = Header(std::string("bad_") + c.fault + ".json");
    const std::string report = std::string("bad_") + c.fault + "_r.json";
    const CommandOutput r = Check(
        log, Driver(std::string("--fault=") + c.fault + " --fault-at=" + std::to_string(c.at)),
        report, "--driver-timeout-s=1");
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_TRUE(std::regex_search(r.err, std::regex("request \\d+ \\((hello|move|axes|locate)\\)")))
        << r.err;
    EXPECT_NE(r.err.find(c.expected), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("nan"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(Path(report)));
    ExpectLoggedPrefix(log, reference);
  }
}

// A crash bigger than the room the check leaves below the tool (2 mm):
// the first locate is saved, and the run stops before the next move.
TEST_F(RunCheckTest, ACrashBeyondTheChecksRoomStopsBeforeTheNextMove) {
  const std::string crash = "--tool-shift=0,0,3";
  const std::string log = Header("big.json", crash);
  const CommandOutput r = Check(log, Driver(crash), "big_r.json");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("more than the 2"), std::string::npos) << r.err;
  EXPECT_EQ(Observations(log).size(), 1u);
  EXPECT_FALSE(fs::exists(Path("big_r.json")));
  EXPECT_EQ(r.out.find("\"op\":\"move\"", r.out.find("\"op\":\"locate\"")), std::string::npos)
      << r.out;
}

TEST_F(RunCheckTest, BadFlagsAndLogsAreRefusedBeforeTheDriverStarts) {
  const std::string log = Header("flags.json");
  auto run = [&](const std::string& args) {
    return RunBeamcal("run --plan=check --session=" + log + " '--driver=" + Driver() + "' " + args);
  };
  const std::string out = " --out=" + Path("flags_r.json");
  EXPECT_EQ(run("--tolerance-mm=0.2" + out).exit_code, 2);                 // No --calibration.
  EXPECT_EQ(run("--calibration=" + Path("cal.json") + out).exit_code, 2);  // No tolerance.
  EXPECT_EQ(run("--calibration=" + Path("cal.json") + " --tolerance-mm=0.2").exit_code, 2);
  EXPECT_EQ(run("--calibration=" + Path("cal.json") + " --tolerance-mm=0.2 --tool=gripper" + out)
                .exit_code,
            2);
  const CommandOutput over =
      run("--calibration=" + Path("cal.json") + " --tolerance-mm=0.2 --update=" + log + out);
  EXPECT_EQ(over.exit_code, 2);
  EXPECT_NE(over.err.find("--update would overwrite the run log"), std::string::npos) << over.err;
  // Nothing was sent: the driver never started.
  EXPECT_EQ(over.out.find("-> 1"), std::string::npos);

  // A calibration run's log is not this check's: refused without a move.
  const std::string calibration_log = Path("cal_session.json");
  const CommandOutput other = Check(calibration_log, Driver(), "other_r.json");
  EXPECT_EQ(other.exit_code, 2) << other.err;
  EXPECT_NE(other.err.find("not this plan's log"), std::string::npos) << other.err;
  // Nor a check log whose first locate was taken elsewhere: 5 mm beside the
  // pose the plan commands.
  const std::string moved = Header("moved.json");
  ASSERT_EQ(Check(moved, Driver(), "moved_r.json").exit_code, 0);
  Json session = Json::parse(ReadAll(moved));
  session["observations"][0]["flange"]["p"][0] =
      session["observations"][0]["flange"]["p"][0].get<double>() + 5.0;
  std::ofstream(moved) << session.dump();
  const CommandOutput replanned = Check(moved, Driver(), "moved_r2.json");
  EXPECT_EQ(replanned.exit_code, 2) << replanned.err;
  EXPECT_NE(replanned.err.find("logged observation 0"), std::string::npos) << replanned.err;
  EXPECT_EQ(replanned.out.find("\"op\":\"move\""), std::string::npos) << replanned.out;
}

}  // namespace
}  // namespace beamcal
