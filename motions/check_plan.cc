#include "motions/check_plan.h"

#include <cmath>

#include "core/option_check.h"
#include "locate/locate.h"

namespace beamcal {

Status CheckPlanOptions::Check() const {
  return OptionCheck("CheckPlanOptions")
      .Greater("detect_mm", detect_mm, 0.0)
      .Greater("power", power, 0.0)
      .Less("power", power, 1.0)
      .Greater("alpha", alpha, 0.0)
      .Less("alpha", alpha, 1.0)
      .AtLeast("max_locates", max_locates, 1)
      .That(tcp_in_sensor.allFinite(), "tcp_in_sensor", "must be finite")
      .AtLeast("spread_mm", spread_mm, 0.0)
      .AtLeast("tilt_deg", tilt_deg, 0.0)
      .Less("tilt_deg", tilt_deg, 80.0)
      .Greater("sigma_tcp[0]", sigma_tcp[0], 0.0)
      .Greater("sigma_tcp[1]", sigma_tcp[1], 0.0)
      .Greater("sigma_tcp[2]", sigma_tcp[2], 0.0)
      .AtLeast("move_s", move_s, 0.0)
      .AtLeast("locate_s", locate_s, 0.0);
}

std::vector<CheckTarget> CheckCandidates(const CalibrationResult& calibration,
                                         const Eigen::Vector3d& tcp_in_flange,
                                         const CheckPlanOptions& options, int count) {
  const double tilt = std::tan(options.tilt_deg * kDegToRad);
  const double s = options.spread_mm;
  // (shank direction in {S}, spin about it in deg, TCP offset from the centre).
  struct Cycle {
    Eigen::Vector3d shank;
    double spin_deg;
    Eigen::Vector3d move;
  };
  const Cycle cycle[] = {
      {{0, 0, 1}, 0, {0, 0, 0}},    {{tilt, 0, 1}, 0, {0, 0, 0}},    {{0, tilt, 1}, 0, {0, 0, 0}},
      {{0, 0, 1}, 90, {s, 0, 0}},   {{-tilt, 0, 1}, 0, {0, s, 0}},   {{0, -tilt, 1}, 0, {-s, 0, 0}},
      {{0, 0, 1}, -90, {0, -s, 0}}, {{tilt, tilt, 1}, 0, {0, 0, 0}},
  };
  const int n = sizeof(cycle) / sizeof(cycle[0]);
  std::vector<CheckTarget> targets;
  for (int i = 0; i < count; ++i) {
    const Cycle& c = cycle[i % n];
    CheckTarget t;
    t.tcp_in_sensor = options.tcp_in_sensor + c.move;
    // The flange origin sits at TCP - R t: the shank (TCP to flange) is -R t / |t|.
    const Eigen::Vector3d shank = c.shank.normalized();
    const Eigen::Quaterniond sensor_from_flange =
        Eigen::AngleAxisd(c.spin_deg * kDegToRad, shank) *
        Eigen::Quaterniond::FromTwoVectors(tcp_in_flange.normalized(), -shank);
    t.base_from_flange = FlangeForTcp(calibration.base_from_sensor,
                                      calibration.base_from_sensor.rotation * sensor_from_flange,
                                      tcp_in_flange, t.tcp_in_sensor);
    t.stage = "check-" + std::to_string(i);
    targets.push_back(t);
  }
  return targets;
}

Session CheckPlanSession(const CalibrationResult& calibration, const SensorSpec& sensor,
                         const std::string& tool, const std::vector<CheckTarget>& targets) {
  Session session;
  session.sensor = sensor;
  for (const ToolResult& t : calibration.tools) {
    Tool declared;
    declared.name = t.name;
    declared.radius = t.radius.value_or(0.0);
    session.tools.push_back(declared);
  }
  for (const CheckTarget& t : targets) {
    Observation o;
    o.id = t.stage;
    o.tool = tool;
    o.stage = "check";
    o.base_from_flange = t.base_from_flange;
    session.observations.push_back(o);
  }
  return session;
}

StatusOr<CheckPlan> PlanCheck(const CalibrationResult& calibration,
                              const CheckPlanOptions& options) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  if (calibration.tools.empty()) return Status::InvalidInput("tools: the calibration has none");
  const ToolResult* tool = &calibration.tools.front();
  if (!options.tool.empty()) {
    tool = nullptr;
    for (const ToolResult& t : calibration.tools)
      if (t.name == options.tool) tool = &t;
    if (!tool)
      return Status::InvalidInput("--tool: \"" + options.tool +
                                  "\" is not a tool of the calibration");
  }
  ToolCheckOptions check;
  check.alpha = options.alpha;
  SensorSpec sensor;
  sensor.sigma_tcp_xyz = options.sigma_tcp;
  const std::vector<CheckTarget> all =
      CheckCandidates(calibration, tool->offset, options, options.max_locates);
  CheckPlan plan;
  plan.tool = tool->name;
  for (int n = 1; n <= options.max_locates; ++n) {
    const std::vector<CheckTarget> targets(all.begin(), all.begin() + n);
    StatusOr<ToolCheckPrediction> p =
        PredictToolCheck(calibration, CheckPlanSession(calibration, sensor, tool->name, targets),
                         options.sigma_tcp, check);
    if (!p.ok()) return p.status();
    const double power = p->WorstCasePower(0, options.detect_mm, options.alpha);
    if (n == 1) plan.single_locate_power = power;
    plan.targets = targets;
    plan.prediction = *p;
    plan.power = power;
    plan.met = power >= options.power && (!options.separate_sensor || p->sensor_rank >= 3);
    if (plan.met) break;
  }
  plan.cycle_time_s = plan.targets.size() * (options.move_s + options.locate_s);
  return plan;
}

Status RunCheckPlan(const CheckPlan& plan, Cell* cell, Session* session) {
  BEAMCAL_RETURN_IF_ERROR(cell->MountTool(plan.tool).WithPrefix("mount " + plan.tool));
  double radius = 0.0;
  for (const Tool& t : cell->tools())
    if (t.name == plan.tool) radius = t.radius;
  for (const CheckTarget& target : plan.targets) {
    // Beams clear below the expected TCP before the robot moves in, as the
    // procedure places them (clearance plus room for a shift of a few mm).
    constexpr double kClearanceMm = 3.0, kShiftRoomMm = 2.0;
    SensorAxes q = cell->Axes();
    q.x = target.tcp_in_sensor.x();
    q.y = target.tcp_in_sensor.y();
    q.z = target.tcp_in_sensor.z() - radius - kClearanceMm - kShiftRoomMm;
    BEAMCAL_RETURN_IF_ERROR(cell->MoveAxes(q).WithPrefix("sensor move before " + target.stage));
    BEAMCAL_RETURN_IF_ERROR(
        cell->MoveFlange(target.base_from_flange).WithPrefix("flange move to " + target.stage));
    LocateRequest request;
    request.expected_tcp_in_sensor = target.tcp_in_sensor;
    request.search_radius_mm = 5.0;
    request.search_height_mm = 2.0 * (kClearanceMm + kShiftRoomMm) + radius;
    const LocateResult located = LocateOn(cell, radius, request);
    StatusOr<Observation> o =
        ObservationFromLocate(located, target.base_from_flange, target.stage, plan.tool, "check");
    if (!o.ok()) return o.status().WithPrefix("locate at " + target.stage);
    session->observations.push_back(*o);
  }
  return Status::Ok();
}

}  // namespace beamcal
