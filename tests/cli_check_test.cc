// End-to-end: simulate a calibration, plan and simulate checks against it
// (with crashes), and beamcal check's exits, report, --update and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/session_io.h"
#include "tests/check_util.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

class CliCheckTest : public CalibratedCellTest {
 protected:
  static CommandOutput SimulateCheck(const std::string& name, const std::string& shifts) {
    return RunBeamcal("simulate --plan=check --scenario=paper --seed=11 --calibration=" +
                      Path("cal.json") + " " + shifts + " --out=" + Path(name));
  }
  static CommandOutput Check(const std::string& calibration, const std::string& session,
                             const std::string& extra) {
    return RunBeamcal("check --calibration=" + Path(calibration) + " --session=" + Path(session) +
                      " --tolerance-mm=0.2 " + extra);
  }
};

TEST_F(CliCheckTest, PlanSaysItsPowerAndTheSensor) {
  const CommandOutput r = RunBeamcal("plan --plan=check --calibration=" + Path("cal.json") +
                                     " --out=" + Path("p.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json plan = Json::parse(ReadAll(Path("p.json")));
  EXPECT_EQ(plan["format"], "beamcal-check-plan");
  EXPECT_GE(plan["power"].get<double>(), 0.95);
  EXPECT_TRUE(plan["met"].get<bool>());
  EXPECT_TRUE(plan["sensor_separated"].get<bool>());
  EXPECT_EQ(plan["targets"].size(), plan["locates"].get<size_t>());
}

TEST_F(CliCheckTest, UnchangedToolIsExit0WithTheReportsFields) {
  ASSERT_EQ(SimulateCheck("same.json", "").exit_code, 0);
  const CommandOutput r = Check("cal.json", "same.json", "--out=" + Path("r.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json report = Json::parse(ReadAll(Path("r.json")));
  EXPECT_EQ(report["format"], "beamcal-check");
  EXPECT_EQ(report["version"], 1);
  EXPECT_EQ(report["calibration"]["file"], "cal.json");
  EXPECT_EQ(report["calibration"]["sha256"].get<std::string>().size(), 64u);
  EXPECT_EQ(report["verdict"], "ok");
  EXPECT_EQ(report["tolerance_mm"], 0.2);
  EXPECT_EQ(report["alpha"], 0.01);
  const Json& torch = report["tools"]["torch"];
  for (const char* field : {"offset_before", "offset_now", "shift_mm", "shift_sigma_mm"})
    EXPECT_EQ(torch[field].size(), 3u) << field;
  EXPECT_EQ(torch["dof"], 3);
  EXPECT_EQ(torch["verdict"], "unchanged");
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(torch["shift_mm"][k].get<double>(),
                torch["offset_now"][k].get<double>() - torch["offset_before"][k].get<double>(),
                1e-9);
  EXPECT_EQ(report["sensor"]["verdict"], "unchanged");
  EXPECT_EQ(report["sensor"]["dof"], 3);
  EXPECT_FALSE(report["advice"].get<std::string>().empty());
}

// A session declaring the robot's pose noise (top level, or per observation
// as a controller reports it) is checked with it: each shift's sigma is at
// least sigma_p / sqrt(3) = 0.0115 mm (3 locates at 3 poses, each with at
// least the robot's 0.02 mm per axis; the stored calibration and the sensor
// only add), where without it the shift is known to 0.007 mm or better.
TEST_F(CliCheckTest, DeclaredRobotNoiseIsCheckedWithIt) {
  ASSERT_EQ(SimulateCheck("robot.json", "").exit_code, 0);
  const CommandOutput exact = Check("cal.json", "robot.json", "--out=" + Path("exact_r.json"));
  ASSERT_EQ(exact.exit_code, 0) << exact.err;
  Json session = Json::parse(ReadAll(Path("robot.json")));
  session["robot"] = {{"sigma_p", 0.02}, {"sigma_rot_deg", 0.005}};
  std::ofstream(Path("robot.json")) << session.dump();
  const CommandOutput r = Check("cal.json", "robot.json", "--out=" + Path("robot_r.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Json without = Json::parse(ReadAll(Path("exact_r.json")))["tools"]["torch"];
  const Json with = Json::parse(ReadAll(Path("robot_r.json")))["tools"]["torch"];
  EXPECT_EQ(with["verdict"], "unchanged");
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(without["shift_sigma_mm"][k].get<double>(), 0.007) << k;
    EXPECT_GT(with["shift_sigma_mm"][k].get<double>(), 0.02 / std::sqrt(3.0)) << k;
  }
  // simulate --plan=check with the robot's repeatability declares it.
  ASSERT_EQ(SimulateCheck("robot_sim.json", "--robot-mm=0.02 --robot-deg=0.005").exit_code, 0);
  const Json simulated = Json::parse(ReadAll(Path("robot_sim.json")));
  EXPECT_EQ(simulated["robot"]["sigma_p"], 0.02);
  EXPECT_EQ(simulated["robot"]["sigma_rot_deg"], 0.005);
  EXPECT_EQ(Check("cal.json", "robot_sim.json", "").exit_code, 0);
  EXPECT_EQ(SimulateCheck("robot_bad.json", "--robot-mm=20").exit_code, 2);
  // Per observation instead: the same numbers.
  session.erase("robot");
  for (Json& o : session["observations"])
    o["robot"] = {{"sigma_p", 0.02}, {"sigma_rot_deg", 0.005}};
  std::ofstream(Path("robot.json")) << session.dump();
  ASSERT_EQ(Check("cal.json", "robot.json", "--out=" + Path("robot_r2.json")).exit_code, 0);
  EXPECT_EQ(Json::parse(ReadAll(Path("robot_r2.json")))["tools"]["torch"]["shift_sigma_mm"],
            with["shift_sigma_mm"]);
}

// Locates scattered 0.1 mm about where the tool and sensor put them (sigma
// about 0.003 mm): no shift explains them, and the warning names robot pose
// noise and its field.
TEST_F(CliCheckTest, MisfitWarnsOfRobotPoseNoise) {
  ASSERT_EQ(SimulateCheck("scattered.json", "").exit_code, 0);
  Json session = Json::parse(ReadAll(Path("scattered.json")));
  ASSERT_GE(session["observations"].size(), 3u);
  const double scatter[3][3] = {{0.1, 0, 0}, {0, -0.1, 0.1}, {-0.1, 0.1, 0}};
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k)
      session["observations"][i]["tcp_S"][k] =
          session["observations"][i]["tcp_S"][k].get<double>() + scatter[i][k];
  std::ofstream(Path("scattered.json")) << session.dump();
  const CommandOutput r = Check("cal.json", "scattered.json", "--out=" + Path("scattered_r.json"));
  EXPECT_NE(r.err.find("beamcal: warning: the check's residuals are too large"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("robot pose noise is the usual cause"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("robot: {sigma_p, sigma_rot_deg}"), std::string::npos) << r.err;
  const Json report = Json::parse(ReadAll(Path("scattered_r.json")));
  ASSERT_TRUE(report.contains("warnings"));
}

TEST_F(CliCheckTest, CrashIsExit5ThenUpdateMakesItOk) {
  ASSERT_EQ(SimulateCheck("crash.json", "--tool-shift=-0.4,0.1,0").exit_code, 0);
  const CommandOutput r = Check("cal.json", "crash.json",
                                "--out=" + Path("crash_r.json") + " --update=" + Path("new.json"));
  ASSERT_EQ(r.exit_code, 5) << r.err;
  EXPECT_NE(r.out.find("mostly along -x of the flange"), std::string::npos) << r.out;
  const Json report = Json::parse(ReadAll(Path("crash_r.json")));  // Written for exit 5.
  EXPECT_EQ(report["verdict"], "out-of-tolerance");
  EXPECT_EQ(report["tools"]["torch"]["verdict"], "out-of-tolerance");
  // sigma 0.003 mm per located coordinate: the shift to well within 0.03 mm.
  EXPECT_NEAR(report["tools"]["torch"]["shift_mm"][0].get<double>(), -0.4, 0.03);
  const StatusOr<CalibrationResult> updated = ReadResultFile(Path("new.json"));
  ASSERT_TRUE(updated.ok()) << updated.status().message();
  const StatusOr<CalibrationResult> stored = ReadResultFile(Path("cal.json"));
  EXPECT_NEAR(updated->tools[0].offset.x() - stored->tools[0].offset.x(), -0.4, 0.03);
  EXPECT_EQ(updated->base_from_sensor.translation, stored->base_from_sensor.translation);
  // The same tool checked against the update: unchanged.
  ASSERT_EQ(SimulateCheck("again.json", "--tool-shift=-0.4,0.1,0 --seed=12").exit_code, 0);
  EXPECT_EQ(Check("new.json", "again.json", "--out=" + Path("again_r.json")).exit_code, 0);
}

TEST_F(CliCheckTest, MovedSensorIsExit5SensorMoved) {
  ASSERT_EQ(SimulateCheck("sensor.json", "--sensor-shift=0,0.3,0").exit_code, 0);
  const CommandOutput r = Check("cal.json", "sensor.json", "");  // The report on stdout.
  ASSERT_EQ(r.exit_code, 5) << r.err;
  const Json report = Json::parse(r.out);
  EXPECT_EQ(report["verdict"], "sensor-moved");
  EXPECT_EQ(report["sensor"]["verdict"], "moved");
  EXPECT_NEAR(report["sensor"]["shift_p_mm"][1].get<double>(), 0.3, 0.03);
}

TEST_F(CliCheckTest, BadInputIsExit2NamingTheFieldAndWritesNothing) {
  ASSERT_EQ(SimulateCheck("same2.json", "").exit_code, 0);
  Json bad = Json::parse(ReadAll(Path("cal.json")));
  bad["covariance"]["matrix"][0] = "oops";
  { std::ofstream(Path("bad.json")) << bad.dump(); }
  CommandOutput r = Check("bad.json", "same2.json", "--out=" + Path("none.json"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("bad.json"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("covariance.matrix"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(Path("none.json")));

  r = RunBeamcal("check --calibration=" + Path("cal.json") + " --session=" + Path("same2.json"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--tolerance-mm"), std::string::npos) << r.err;
  r = Check("cal.json", "same2.json", "--alpha=2");
  EXPECT_EQ(r.exit_code, 2);
  r = Check("same2.json", "same2.json", "");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("beamcal-result"), std::string::npos) << r.err;
  r = RunBeamcal("simulate --plan=check --calibration=" + Path("cal.json") +
                 " --tool-shift=400,0,0 --out=" + Path("x.json"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("in mm"), std::string::npos) << r.err;
}

TEST_F(CliCheckTest, HistoryFlagsADriftBeforeItLeavesTheTolerance) {
  // Four checks a day apart with the tool creeping 0.03 mm/day along x of
  // {F}; the located TCP's sigma (0.003 mm) makes the slope's sigma about
  // 0.002 mm/day, so the drift is far past alpha while the last check is
  // still inside the 0.2 mm tolerance.
  const std::string reports = Path("reports"), charts = Path("charts");
  fs::create_directories(reports);
  fs::create_directories(charts);
  fs::copy_file(Path("cal.json"), reports + "/cal.json");
  for (int day = 1; day <= 4; ++day) {
    const std::string name = "day" + std::to_string(day);
    ASSERT_EQ(
        SimulateCheck(name + ".json", "--seed=" + std::to_string(30 + day) +
                                          " --tool-shift=" + std::to_string(0.03 * day) + ",0,0")
            .exit_code,
        0);
    ASSERT_EQ(
        Check("cal.json", name + ".json", "--out=" + reports + "/" + name + ".json").exit_code, 0);
    Json report = Json::parse(ReadAll(reports + "/" + name + ".json"));
    report["created_utc"] = "2030-01-0" + std::to_string(day) + "T08:00:00Z";
    std::ofstream(reports + "/" + name + ".json") << report.dump();
  }
  const CommandOutput r = RunBeamcal("history --reports=" + reports + " --out=" + charts);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("DRIFT"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("leaves the 0.2 mm tolerance"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::exists(charts + "/history.csv"));
  EXPECT_TRUE(fs::exists(charts + "/history_torch.png"));
  // A report with a broken time is refused, naming the file and the field.
  Json report = Json::parse(ReadAll(reports + "/day1.json"));
  report["created_utc"] = "yesterday";
  std::ofstream(reports + "/day1.json") << report.dump();
  const CommandOutput bad = RunBeamcal("history --reports=" + reports);
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("day1.json: created_utc"), std::string::npos) << bad.err;
}

}  // namespace
}  // namespace beamcal
