#include "sim/simulated_cell.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "core/option_check.h"
#include "sim/synthetic.h"

namespace beamcal {
namespace {

std::string Mm(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.4g", v);
  return buffer;
}

std::string AxesText(const SensorAxes& q) {
  return "(" + Mm(q.x) + ", " + Mm(q.y) + ", " + Mm(q.z) + ", " + Mm(q.theta_deg) + " deg)";
}

bool Finite(const SensorAxes& q) {
  return std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z) &&
         std::isfinite(q.theta_deg);
}

Status CheckTravel(const Travel& travel, const SensorAxes& q) {
  if (!Finite(q)) return Status::InvalidInput("sensor axes " + AxesText(q) + " are not finite");
  const struct {
    const char* name;
    double value;
    const AxisRange& range;
  } axes[] = {{"x", q.x, travel.x},
              {"y", q.y, travel.y},
              {"z", q.z, travel.z},
              {"theta_deg", q.theta_deg, travel.theta_deg}};
  for (const auto& a : axes) {
    if (!a.range.Contains(a.value))
      return Status::InvalidInput("sensor axes " + AxesText(q) + ": " + a.name + " = " +
                                  Mm(a.value) + " is outside the travel [" + Mm(a.range.min) +
                                  ", " + Mm(a.range.max) + "]");
  }
  return Status::Ok();
}

// Merges overlapping intervals in place (sorted by lo first).
void Merge(std::vector<Interval>* intervals) {
  std::sort(intervals->begin(), intervals->end(),
            [](const Interval& a, const Interval& b) { return a.lo < b.lo; });
  size_t out = 0;
  for (size_t i = 0; i < intervals->size(); ++i) {
    if (out > 0 && (*intervals)[i].lo <= (*intervals)[out - 1].hi) {
      (*intervals)[out - 1].hi = std::max((*intervals)[out - 1].hi, (*intervals)[i].hi);
    } else {
      (*intervals)[out++] = (*intervals)[i];
    }
  }
  intervals->resize(out);
}

}  // namespace

Status SimulatedCellOptions::Check() const {
  return OptionCheck("SimulatedCellOptions")
      .Greater("robot_speed_mm_s", robot_speed_mm_s, 0.0)
      .Greater("robot_speed_deg_s", robot_speed_deg_s, 0.0)
      .Greater("axis_speed_mm_s", axis_speed_mm_s, 0.0)
      .Greater("theta_speed_deg_s", theta_speed_deg_s, 0.0)
      .Greater("scan_speed_mm_s", scan_speed_mm_s, 0.0)
      .Greater("sweep_speed_deg_s", sweep_speed_deg_s, 0.0)
      .AtLeast("robot_settle_s", robot_settle_s, 0.0)
      .AtLeast("tool_change_s", tool_change_s, 0.0)
      .AtLeast("axis_settle_s", axis_settle_s, 0.0)
      .AtLeast("robot_repeatability_mm", robot_repeatability_mm, 0.0)
      .AtLeast("robot_repeatability_deg", robot_repeatability_deg, 0.0)
      .AtLeast("sigma_sweep_deg", sigma_sweep_deg, 0.0)
      .AtLeast("latency_s", latency_s, 0.0)
      .AtLeast("spurious_probability", spurious_probability, 0.0)
      .AtMost("spurious_probability", spurious_probability, 1.0)
      .Greater("spurious_length_mm", spurious_length_mm, 0.0)
      .AtLeast("clearance_below_mm", clearance_below_mm, 0.0)
      .Greater("clear_height_mm", clear_height_mm, 0.0);
}

SimulatedCell::SimulatedCell(const Scenario& scenario, const SimulatedCellOptions& options,
                             std::mt19937_64* rng)
    : scenario_(scenario),
      options_(options),
      rng_(rng),
      sensor_from_base_(scenario.base_from_sensor.Inverse()),
      tools_(scenario.SessionSkeleton().tools),
      commanded_(scenario.start_base_from_flange),
      actual_(scenario.start_base_from_flange),
      axes_(scenario.start_axes) {
  capsule_ = CapsuleFor(actual_, scenario_.tools[mounted_]);
}

StatusOr<std::unique_ptr<SimulatedCell>> SimulatedCell::Create(const Scenario& scenario,
                                                               const SimulatedCellOptions& options,
                                                               std::mt19937_64* rng) {
  CHECK(rng != nullptr);  // The caller's generator, not input.
  BEAMCAL_RETURN_IF_ERROR(options.Check().WithPrefix("simulated cell"));
  if (scenario.tools.empty())
    return Status::InvalidInput("simulated cell: the scenario has no tool");
  for (const ToolTruth& t : scenario.tools)
    if (!(t.radius > 0.0))
      return Status::InvalidInput("simulated cell: tool " + t.name + " has no positive radius");
  std::unique_ptr<SimulatedCell> cell(new SimulatedCell(scenario, options, rng));
  BEAMCAL_RETURN_IF_ERROR(cell->CheckSensorMove(cell->axes_).WithPrefix("simulated cell start"));
  BEAMCAL_RETURN_IF_ERROR(
      cell->CheckPlacement(cell->capsule_.tcp, cell->axes_).WithPrefix("simulated cell start"));
  return cell;
}

Capsule SimulatedCell::CapsuleFor(const Pose& base_from_flange, const ToolTruth& tool) const {
  const Pose sensor_from_flange = sensor_from_base_ * base_from_flange;
  Capsule c;
  c.tcp = sensor_from_flange * tool.tcp_in_flange;
  c.top = sensor_from_flange.translation;
  c.radius = tool.radius + 0.5 * scenario_.sensor.beam_width;
  return c;
}

Pose SimulatedCell::Perturbed(const Pose& commanded) {
  return ReachedPose(commanded,
                     RobotNoise{options_.robot_repeatability_mm, options_.robot_repeatability_deg},
                     [this] { return Normal(); });
}

Status SimulatedCell::CheckPlacement(const Eigen::Vector3d& tcp, const SensorAxes& q) const {
  const double height = tcp.z() - q.z;
  if (height > options_.clear_height_mm) return Status::Ok();
  const double distance = std::hypot(tcp.x() - q.x, tcp.y() - q.y);
  const double central = scenario_.sensor.CentralCircleRadius();
  if (distance > central)
    return Status::InvalidInput("the TCP would be " + Mm(distance) +
                                " mm from the beam crossing, outside the central circle (radius " +
                                Mm(central) + " mm)");
  if (-height > options_.clearance_below_mm)
    return Status::InvalidInput("the TCP would be " + Mm(-height) +
                                " mm below the beam plane (collision; the limit is " +
                                Mm(options_.clearance_below_mm) + " mm)");
  return Status::Ok();
}

Status SimulatedCell::CheckSensorMove(const SensorAxes& q) const {
  BEAMCAL_RETURN_IF_ERROR(CheckTravel(scenario_.sensor.travel, q));
  const Eigen::Vector3d& tcp = capsule_.tcp;
  const double distance = std::hypot(tcp.x() - q.x, tcp.y() - q.y);
  if (distance <= 0.5 * scenario_.sensor.sensing_diameter &&
      q.z - tcp.z() > options_.clearance_below_mm)
    return Status::InvalidInput("sensor axes " + AxesText(q) + " would put the beam plane " +
                                Mm(q.z - tcp.z()) + " mm above the TCP (collision; the limit is " +
                                Mm(options_.clearance_below_mm) + " mm)");
  return Status::Ok();
}

Status SimulatedCell::MountTool(const std::string& name) {
  size_t index = scenario_.tools.size();
  for (size_t i = 0; i < scenario_.tools.size(); ++i)
    if (scenario_.tools[i].name == name) index = i;
  if (index == scenario_.tools.size())
    return Status::InvalidInput("tool change refused: no tool \"" + name + "\"");
  const Capsule capsule = CapsuleFor(actual_, scenario_.tools[index]);
  BEAMCAL_RETURN_IF_ERROR(CheckPlacement(capsule.tcp, axes_).WithPrefix("tool change refused"));
  if (index != mounted_) elapsed_s_ += options_.tool_change_s;
  mounted_ = index;
  capsule_ = capsule;
  return Status::Ok();
}

Status SimulatedCell::MoveFlange(const Pose& base_from_flange) {
  if (!base_from_flange.translation.allFinite() ||
      !base_from_flange.rotation.coeffs().allFinite() ||
      std::abs(base_from_flange.rotation.norm() - 1.0) > 1e-6)
    return Status::InvalidInput(
        "flange move refused: the pose is not finite or its quaternion "
        "is not of unit norm");
  const Pose actual = Perturbed(base_from_flange);
  const Capsule capsule = CapsuleFor(actual, scenario_.tools[mounted_]);
  BEAMCAL_RETURN_IF_ERROR(CheckPlacement(capsule.tcp, axes_).WithPrefix("flange move refused"));
  const double distance = (base_from_flange.translation - commanded_.translation).norm();
  const double angle = RotationErrorDeg(base_from_flange.rotation, commanded_.rotation);
  if (distance > 0.0 || angle > 0.0)
    elapsed_s_ +=
        std::max(distance / options_.robot_speed_mm_s, angle / options_.robot_speed_deg_s) +
        options_.robot_settle_s;
  commanded_ = base_from_flange;
  actual_ = actual;
  capsule_ = capsule;
  return Status::Ok();
}

Status SimulatedCell::MoveAxes(const SensorAxes& q) {
  BEAMCAL_RETURN_IF_ERROR(CheckSensorMove(q).WithPrefix("sensor move refused"));
  const double linear =
      std::max({std::abs(q.x - axes_.x), std::abs(q.y - axes_.y), std::abs(q.z - axes_.z)});
  const double angular = std::abs(q.theta_deg - axes_.theta_deg);
  if (linear > 0.0 || angular > 0.0)
    elapsed_s_ +=
        std::max(linear / options_.axis_speed_mm_s, angular / options_.theta_speed_deg_s) +
        options_.axis_settle_s;
  axes_ = q;
  return Status::Ok();
}

StatusOr<std::vector<bool>> SimulatedCell::ReadBeams() {
  std::vector<bool> blocked;
  for (const double beam : scenario_.sensor.beams_deg)
    blocked.push_back(Blocks(capsule_, BeamLineAt(beam, axes_)));
  return blocked;
}

StatusOr<std::vector<Edge>> SimulatedCell::Scan(ScanAxis axis, double to) {
  if (axis == ScanAxis::kUnknown) return Status::InvalidInput("scan refused: no axis given");
  const SensorAxes target = WithAxis(axes_, axis, to);
  BEAMCAL_RETURN_IF_ERROR(CheckSensorMove(target).WithPrefix("scan refused"));
  const bool sweep = axis == ScanAxis::kTheta;
  const double from = AxisValue(axes_, axis);
  const double lo = std::min(from, to), hi = std::max(from, to);
  const double direction = to >= from ? 1.0 : -1.0;
  const double speed = sweep ? options_.sweep_speed_deg_s : options_.scan_speed_mm_s;
  const double sigma = sweep ? options_.sigma_sweep_deg : scenario_.sensor.sigma_edge.value_or(0.0);

  // A droplet is a linear scan's short extra blocked stretch on one beam.
  int droplet_beam = -1;
  Interval droplet;
  if (!sweep && options_.spurious_probability > 0.0 &&
      uniform_(*rng_) < options_.spurious_probability) {
    const int beams = static_cast<int>(scenario_.sensor.beams_deg.size());
    droplet_beam = std::min(beams - 1, static_cast<int>(uniform_(*rng_) * beams));
    droplet.lo = lo + uniform_(*rng_) * std::max(0.0, hi - lo - options_.spurious_length_mm);
    droplet.hi = std::min(hi, droplet.lo + options_.spurious_length_mm);
  }

  // Beam state changes in the order the scan meets them: entering a blocked
  // interval at its near end, leaving it at its far end.
  struct Event {
    double at;
    int beam;
    bool blocked;
  };
  std::vector<Event> events;
  for (int k = 0; k < static_cast<int>(scenario_.sensor.beams_deg.size()); ++k) {
    intervals_.clear();
    AppendBlockedIntervals(capsule_, scenario_.sensor.beams_deg[k], axes_, axis, lo, hi,
                           &intervals_);
    if (k == droplet_beam) intervals_.push_back(droplet);
    Merge(&intervals_);
    for (const Interval& iv : intervals_) {
      if (iv.lo > lo) events.push_back({iv.lo, k, direction > 0.0});
      if (iv.hi < hi) events.push_back({iv.hi, k, direction < 0.0});
    }
  }
  std::sort(events.begin(), events.end(), [direction](const Event& a, const Event& b) {
    return direction * a.at < direction * b.at;
  });
  // A reported position is where the axis was when the (late, jittered)
  // signal arrived, so it stays on the scanned path.
  std::vector<Edge> edges;
  edges.reserve(events.size());
  for (const Event& e : events) {
    double at = e.at + direction * speed * options_.latency_s;
    if (sigma > 0.0) at += sigma * Normal();
    Edge edge;
    edge.beam = e.beam;
    edge.blocked = e.blocked;
    edge.axes = WithAxis(axes_, axis, std::clamp(at, lo, hi));
    edge.scan = axis;
    edges.push_back(edge);
  }
  elapsed_s_ += (hi - lo) / speed;
  axes_ = target;
  return edges;
}

}  // namespace beamcal
