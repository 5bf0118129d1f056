#include "motions/check_plan.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/option_check.h"
#include "glog/logging.h"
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
      .That(!robot || (robot->sigma_p >= 0.0 && robot->sigma_rot_deg >= 0.0 &&
                       std::isfinite(robot->sigma_p) && std::isfinite(robot->sigma_rot_deg)),
            "robot", "its sigmas must be finite and 0 or more")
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
  plan.base_from_sensor = calibration.base_from_sensor;
  plan.tcp_in_flange = tool->offset;
  for (int n = 1; n <= options.max_locates; ++n) {
    const std::vector<CheckTarget> targets(all.begin(), all.begin() + n);
    Session session = CheckPlanSession(calibration, sensor, tool->name, targets);
    session.robot = options.robot;
    StatusOr<ToolCheckPrediction> p =
        PredictToolCheck(calibration, session, options.sigma_tcp, check);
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

namespace {

// The check plan on a cell, step by step, each step recorded for the
// observer as the procedure records its own.
class CheckRun {
 public:
  CheckRun(const CheckPlan& plan, Cell* cell, const Session& session,
           const ProcedureOptions& options, ProcedureObserver* observer)
      : plan_(plan),
        cell_(cell),
        options_(options),
        observer_(observer),
        logged_(session.observations) {
    result_.session = session;
    result_.session.observations.clear();
    for (const Tool& t : session.tools)
      if (t.name == plan.tool) radius_ = t.radius;
    clear_radius_ = radius_ + 0.5 * session.sensor.beam_width;
  }

  Status Run() {
    if (logged_.size() > plan_.targets.size())
      return Status::InvalidInput("the session holds " + std::to_string(logged_.size()) +
                                  " observations, more than the check plan takes (" +
                                  std::to_string(plan_.targets.size()) +
                                  "): it is not this plan's log");
    for (const CheckTarget& target : plan_.targets) {
      ++result_.robot_poses;
      const size_t index = result_.session.observations.size();
      if (index < logged_.size()) {
        BEAMCAL_RETURN_IF_ERROR(CheckLoggedObservation(
            logged_[index], index, plan_.tool, &target.base_from_flange, target.stage, options_));
        ExecutedStep step;
        step.replayed = true;
        BEAMCAL_RETURN_IF_ERROR(Add(logged_[index], target, std::move(step)));
        continue;
      }
      BEAMCAL_RETURN_IF_ERROR(MoveTo(target));
      BEAMCAL_RETURN_IF_ERROR(Locate(target));
    }
    return Status::Ok();
  }

  ProcedureResult Finish(Status status) {
    result_.cycle_time_s = cell_->ElapsedSeconds();
    result_.status = std::move(status);
    return std::move(result_);
  }

 private:
  // The beam plane below the ball bottom by the clearance and the room for a
  // shift, at a TCP the calibration places at `tcp_in_sensor`.
  double Lowered(const Eigen::Vector3d& tcp_in_sensor) const {
    return tcp_in_sensor.z() - clear_radius_ - options_.clearance_mm - kCheckShiftRoomMm;
  }

  // As the procedure moves (ApproachPose): the beams lowered below the tool
  // where it is (as the calibration predicts it) and where it goes, then the
  // crossing under the expected TCP, then the robot.
  Status MoveTo(const CheckTarget& target) {
    const Eigen::Vector3d here =
        plan_.base_from_sensor.Inverse() * (cell_->FlangePose() * plan_.tcp_in_flange);
    BEAMCAL_RETURN_IF_ERROR(
        ApproachPose(cell_, std::min(Lowered(target.tcp_in_sensor), Lowered(here)),
                     target.tcp_in_sensor.head<2>(), target.base_from_flange, target.stage,
                     options_, [this](ExecutedStep step) { return Record(std::move(step)); }));
    flange_ = cell_->FlangePose();
    return Status::Ok();
  }

  Status Locate(const CheckTarget& target) {
    LocateRequest request;
    request.expected_tcp_in_sensor = target.tcp_in_sensor;
    request.search_radius_mm = 5.0;
    request.search_height_mm = 2.0 * (options_.clearance_mm + kCheckShiftRoomMm) + radius_;
    request.two_way = options_.two_way;
    const LocateResult located = LocateOn(cell_, radius_, request, options_.locate);
    // A locate that failed is the cell's failure (as in the procedure), not bad input.
    if (!located.ok())
      return Status::Failed("locating the TCP at the " + target.stage +
                            " pose: " + located.message);
    StatusOr<Observation> o =
        ObservationFromLocate(located, flange_, target.stage, plan_.tool, "check");
    if (!o.ok()) return o.status().WithPrefix("locate at " + target.stage);
    ExecutedStep step;
    step.duration_s = located.duration_s;
    BEAMCAL_RETURN_IF_ERROR(Add(std::move(*o), target, std::move(step)));
    // Saved and reported first: then the gate, before the next move.
    const double off = (located.tcp_in_sensor - target.tcp_in_sensor).norm();
    if (!(off <= kCheckShiftRoomMm)) {
      char text[160];
      std::snprintf(text, sizeof(text),
                    "the TCP was located %.3f mm from where the calibration puts it at %s, more "
                    "than the %g mm a check leaves room for",
                    off, target.stage.c_str(), kCheckShiftRoomMm);
      return Status::Failed(std::string(text) +
                            ": stopping before the next move (the tool or the sensor moved by "
                            "more than a check measures; recalibrate)");
    }
    return Status::Ok();
  }

  Status Add(Observation o, const CheckTarget& target, ExecutedStep step) {
    step.kind = ExecutedStep::Kind::kLocate;
    step.stage = o.stage;
    step.flange = o.base_from_flange;
    step.axes = o.axes.value_or(SensorAxes());
    step.predicted_tcp = target.tcp_in_sensor;
    step.located_tcp = *o.tcp_in_sensor;
    ++result_.locates;
    result_.session.observations.push_back(std::move(o));
    return Record(std::move(step));
  }

  Status Record(ExecutedStep step) {
    result_.steps.push_back(std::move(step));
    return observer_ ? observer_->OnStep(result_.steps.back(), result_) : Status::Ok();
  }

  const CheckPlan& plan_;
  Cell* cell_;
  const ProcedureOptions options_;
  ProcedureObserver* observer_;
  const std::vector<Observation> logged_;
  ProcedureResult result_;
  double radius_ = 0.0;        // Of the ball, for the locate routine.
  double clear_radius_ = 0.0;  // Plus half the beam width, for the clearance.
  Pose flange_;
};

}  // namespace

ProcedureResult RunCheckPlan(const CheckPlan& plan, Cell* cell, const Session& session,
                             const ProcedureOptions& options, ProcedureObserver* observer) {
  CHECK(cell != nullptr);  // A programming error: every caller holds a cell.
  Status refused = options.Check();
  bool declared = false;
  for (const Tool& t : session.tools) declared = declared || t.name == plan.tool;
  if (refused.ok() && !declared)
    refused = Status::InvalidInput("tools: the session does not declare the checked tool \"" +
                                   plan.tool + "\"");
  if (refused.ok() && !cell->HasOwnLocate())
    refused = CheckLocateGeometry(session.sensor, options.locate);
  CheckRun run(plan, cell, session, options, observer);
  return run.Finish(refused.ok() ? run.Run() : refused);
}

}  // namespace beamcal
