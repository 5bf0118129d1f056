// beamcal plan --plan=check --calibration=RESULT.json --out=PLAN.json   and
// beamcal simulate --plan=check --calibration=RESULT.json [--tool-shift=DX,DY,DZ]
//                  [--sensor-shift=DX,DY,DZ] --out=CHECK.json
//
// The simulated cell is the scenario the calibration was made on
// (--scenario, --seed, as `simulate` made it), with the shifts applied: the
// crash happened to the real cell, the plan only knows the stored calibration.
#include <cmath>
#include <iostream>
#include <random>
#include <sstream>

#include "cli/check_flags.h"
#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/format_util.h"
#include "core/json_writer.h"
#include "core/session_io.h"
#include "core/text.h"
#include "locate/locate.h"
#include "motions/check_plan.h"
#include "motions/procedure.h"
#include "sim/scenario.h"
#include "sim/simulated_cell.h"

namespace beamcal::cli {
namespace {

StatusOr<Eigen::Vector3d> ParseShift(const std::string& flag, const std::string& text) {
  std::istringstream in(text);
  Eigen::Vector3d v;
  char comma1 = 0, comma2 = 0;
  in >> v.x() >> comma1 >> v.y() >> comma2 >> v.z();
  std::string rest;
  if (!in || comma1 != ',' || comma2 != ',' || (in >> rest) || !v.allFinite())
    return Status::InvalidInput("--" + flag + "=" + text + ": expected DX,DY,DZ in mm");
  if (v.norm() > 50.0)
    return Status::InvalidInput("--" + flag + "=" + text +
                                ": over 50 mm; the shift is in mm (a crash bends a tool by "
                                "tenths of a mm to a few mm)");
  return v;
}

// The calibration's scenario as `simulate` made it: the same seed gives the
// same random cell; rng continues with the noise.
StatusOr<Scenario> ScenarioFromFlags(std::mt19937_64* rng) {
  if (!(FLAGS_sigma_edge >= 0.0 && FLAGS_sigma_edge <= 1.0))
    return Status::InvalidInput("--sigma-edge: in [0, 1] mm");
  if (FLAGS_scenario == "paper") return PaperScenario(FLAGS_sigma_edge);
  if (FLAGS_scenario == "random") return RandomScenario(rng, FLAGS_sigma_edge);
  return Status::InvalidInput("--scenario: \"" + FLAGS_scenario + "\" is not one of paper, random");
}

struct PlannedCheck {
  Scenario scenario;
  CheckPlan plan;
  CheckPlanOptions options;
};

StatusOr<PlannedCheck> PlanFromFlags(std::mt19937_64* rng) {
  if (FLAGS_calibration.empty())
    return Status::InvalidInput("--plan=check needs --calibration=RESULT.json");
  if (FLAGS_out.empty()) return Status::InvalidInput("--plan=check needs --out=FILE");
  const Status out = CheckOutputFile(FLAGS_out);
  if (!out.ok()) return out.WithPrefix("--out");
  if (!(FLAGS_alpha > 0.0 && FLAGS_alpha < 0.5))
    return Status::InvalidInput("--alpha: a significance level in (0, 0.5)");
  StatusOr<Scenario> scenario = ScenarioFromFlags(rng);
  if (!scenario.ok()) return scenario.status();
  StatusOr<CalibrationResult> calibration = ReadResultFile(FLAGS_calibration);
  if (!calibration.ok()) return calibration.status();
  PlannedCheck p;
  p.scenario = *scenario;
  p.options.tool = FLAGS_tool;
  p.options.alpha = FLAGS_alpha;
  p.options.sigma_tcp = CheckPlanSigma(p.scenario.sensor, FLAGS_two_way);
  StatusOr<RobotNoise> robot = RobotNoiseFromFlags();
  if (!robot.ok()) return robot.status();
  if (!robot->IsZero()) p.options.robot = *robot;
  BEAMCAL_RETURN_IF_ERROR(p.options.Check());
  StatusOr<CheckPlan> plan = PlanCheck(*calibration, p.options);
  if (!plan.ok()) return plan.status().WithPrefix(FLAGS_calibration);
  p.plan = *plan;
  return p;
}

}  // namespace

int RunPlanCheck() {
  std::mt19937_64 rng(FLAGS_seed);
  StatusOr<PlannedCheck> p = PlanFromFlags(&rng);
  if (!p.ok()) return Fail(p.status());
  const CheckPlan& plan = p->plan;
  json::Json targets = json::Json::array();
  for (const CheckTarget& t : plan.targets)
    targets.push_back({{"id", t.stage},
                       {"flange", json::PoseJson(t.base_from_flange)},
                       {"expected_tcp_S", json::Vec(t.tcp_in_sensor)}});
  const Eigen::Matrix3d& c = plan.prediction.shift_covariance.front();
  json::Json doc = {{"format", "beamcal-check-plan"},
                    {"version", 1},
                    {"calibration", FLAGS_calibration},
                    {"tool", plan.tool},
                    {"targets", targets},
                    {"robot_poses", plan.targets.size()},
                    {"locates", plan.targets.size()},
                    {"cycle_time_s", plan.cycle_time_s},
                    {"detect_mm", p->options.detect_mm},
                    {"alpha", p->options.alpha},
                    {"power", plan.power},
                    {"power_target", p->options.power},
                    {"met", plan.met},
                    {"shift_sigma_mm", json::Vec(c.diagonal().cwiseSqrt())},
                    {"sensor_separated", plan.prediction.sensor_rank >= 3},
                    {"sensor_rank", plan.prediction.sensor_rank},
                    {"single_locate_power", plan.single_locate_power},
                    {"sigma_tcp_mm", json::Vec(p->options.sigma_tcp)}};
  if (p->options.robot)
    doc["robot"] = {{"sigma_p", p->options.robot->sigma_p},
                    {"sigma_rot_deg", p->options.robot->sigma_rot_deg}};
  StatusOr<std::string> text = json::DumpFinite(doc);
  if (!text.ok()) return Fail(text.status());
  const Status written = WriteFileAtomically(FLAGS_out, *text);
  if (!written.ok()) return Fail(written);
  std::cout << CheckPlanSummary(p->plan, p->options) << "wrote " << FLAGS_out << "\n";
  return 0;
}

int RunSimulateCheck() {
  std::mt19937_64 rng(FLAGS_seed);
  StatusOr<PlannedCheck> p = PlanFromFlags(&rng);
  if (!p.ok()) return Fail(p.status());
  Scenario now = p->scenario;
  const Status shifted = ApplyShiftFlags(p->plan.tool, &now);
  if (!shifted.ok()) return Fail(shifted);
  // The robot reaches each pose to --robot-mm/--robot-deg, and the check
  // session declares it (as simulate's calibration sessions do).
  const RobotNoise robot = p->options.robot.value_or(RobotNoise());
  SimulatedCellOptions cell_options;
  cell_options.robot_repeatability_mm = robot.sigma_p;
  cell_options.robot_repeatability_deg = robot.sigma_rot_deg;
  StatusOr<std::unique_ptr<SimulatedCell>> cell = SimulatedCell::Create(now, cell_options, &rng);
  if (!cell.ok()) return Fail(cell.status());
  // The cell's header: sensor, tools and the truth now; the locate's noise
  // predicted from the edge noise.
  Session session = now.SessionSkeleton();
  SetLocateNoise(FLAGS_two_way, LocateOptions(), &session);
  if (!robot.IsZero()) session.robot = robot;
  const Status mounted = (*cell)->MountTool(p->plan.tool);
  if (!mounted.ok()) return Fail(mounted);
  ProcedureOptions options;
  options.two_way = FLAGS_two_way;
  const ProcedureResult ran = RunCheckPlan(p->plan, cell->get(), session, options);
  if (!ran.status.ok())
    return Fail(Status::Failed("the check plan stopped after " +
                               std::to_string(ran.session.observations.size()) +
                               " locates: " + ran.status.message()));
  session = ran.session;
  const Status written = WriteSessionFile(session, FLAGS_out);
  if (!written.ok()) return Fail(written);
  std::cout << "simulated the check of \"" << p->plan.tool << "\" on the " << FLAGS_scenario
            << " scenario (seed " << FLAGS_seed << ", tool shift " << FLAGS_tool_shift
            << " mm in {F}, sensor shift " << FLAGS_sensor_shift
            << " mm in {B}): " << session.observations.size() << " locates, "
            << Fixed((*cell)->ElapsedSeconds(), 1) << " s\nwrote " << FLAGS_out << "\n";
  return 0;
}

Status ApplyShiftFlags(const std::string& tool, Scenario* scenario) {
  StatusOr<Eigen::Vector3d> tool_shift = ParseShift("tool-shift", FLAGS_tool_shift);
  if (!tool_shift.ok()) return tool_shift.status();
  StatusOr<Eigen::Vector3d> sensor_shift = ParseShift("sensor-shift", FLAGS_sensor_shift);
  if (!sensor_shift.ok()) return sensor_shift.status();
  bool found = false;
  for (ToolTruth& t : scenario->tools)
    if (t.name == tool) {
      t.tcp_in_flange += *tool_shift;
      found = true;
    }
  if (!found)
    return Status::InvalidInput("tool \"" + tool + "\" is not a tool of the " + FLAGS_scenario +
                                " scenario");
  scenario->base_from_sensor.translation += *sensor_shift;
  return Status::Ok();
}

Eigen::Vector3d CheckPlanSigma(const SensorSpec& sensor, bool two_way) {
  const std::optional<Eigen::Vector3d> given = sensor.TcpSigma();
  if (given && (given->array() > 0.0).all()) return *given;
  const double sigma_edge =
      sensor.sigma_edge && *sensor.sigma_edge > 0.0 ? *sensor.sigma_edge : 0.01;
  return PredictedTcpSigma(sensor, sigma_edge, two_way);
}

std::string CheckPlanSummary(const CheckPlan& plan, const CheckPlanOptions& options) {
  std::ostringstream s;
  s << "check plan for \"" << plan.tool << "\": " << plan.targets.size() << " robot poses, "
    << plan.targets.size() << " locates, cycle time about " << Fixed(plan.cycle_time_s, 0)
    << " s; power " << Fixed(100.0 * plan.power, 1) << "% against a " << options.detect_mm
    << " mm tool shift at alpha " << options.alpha << "; the sensor shift "
    << (plan.prediction.sensor_rank >= 3
            ? "is told apart (" + std::to_string(plan.prediction.sensor_rank) + " directions)"
            : "is not told apart")
    << "; one locate alone: power " << Fixed(100.0 * plan.single_locate_power, 1)
    << "%, sensor not tested"
    << (plan.met ? "" : " (the target is not met within the longest plan)") << "\n";
  return s.str();
}

}  // namespace beamcal::cli
