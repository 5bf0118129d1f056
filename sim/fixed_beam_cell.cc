#include "sim/fixed_beam_cell.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "core/option_check.h"
#include "sim/beam_model.h"
#include "sim/bracketing.h"

namespace beamcal {
namespace {

// A pass must keep the flange's orientation to this angle, deg: the same
// orientation up to the rounding of a pose written and read back (the pass
// is simulated at `from`'s; 1e-6 deg moves a 300 mm tool's tip 5e-6 mm).
constexpr double kMaxPassTurnDeg = 1e-6;

SensorSpec ForkSensor(const ForkGeometry& fork) {
  SensorSpec sensor;
  sensor.beams_deg.clear();
  sensor.has_travel = false;
  sensor.beam_width = fork.beam_width;
  if (fork.sigma_edge > 0.0) sensor.sigma_edge = fork.sigma_edge;
  for (int k = 0; k < fork.beams; ++k) {
    const double a = k * fork.angle_deg * kDegToRad;
    BeamLine beam;
    beam.point = Eigen::Vector3d(0.0, 0.0, k * fork.plane_gap_mm);
    beam.direction = Eigen::Vector3d(std::cos(a), std::sin(a), 0.0);
    sensor.beams.push_back(beam);
  }
  return sensor;
}

// The start: the tool hanging straight down 30 mm above the fork's centre.
void SetStart(Scenario* s) {
  const ToolTruth& tool = s->tools.front();
  s->start_base_from_flange = FlangePoseForTcp(
      s->base_from_sensor, tool.tcp_in_flange,
      ForkCentre(s->sensor) + Eigen::Vector3d(0.0, 0.0, 30.0), Eigen::Vector3d::UnitZ());
}

// An edge found on a pass: the path parameter of the true transition (mm
// from the start), the beam and its new state.
struct Transition {
  double s = 0.0;
  int beam = 0;
  bool blocked = false;
};

}  // namespace

Scenario ForkScenario(const ForkGeometry& fork) {
  Scenario s;
  s.name = "fork";
  s.sensor = ForkSensor(fork);
  s.base_from_sensor =
      Pose(Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d(0.1, -0.2, 1.0).normalized())),
           Eigen::Vector3d(850.0, -120.0, 310.0));
  ToolTruth pin;
  pin.name = "pin";
  pin.radius = 1.5;
  pin.tcp_in_flange = Eigen::Vector3d(2.5, -1.5, 160.0);
  s.tools = {pin};
  SetStart(&s);
  return s;
}

Scenario RandomForkScenario(const ForkGeometry& fork, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * unit(*rng); };
  Scenario s = RandomScenario(rng);  // For the sensor's pose.
  // The frame a symmetric fork's lines give up to a half turn about z is
  // the one whose x is along x of {B} (the classic method's convention).
  if ((s.base_from_sensor.rotation * Eigen::Vector3d::UnitX()).x() < 0.0)
    s.base_from_sensor.rotation =
        s.base_from_sensor.rotation *
        Eigen::Quaterniond(Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitZ()));
  s.name = "random-fork";
  s.sensor = ForkSensor(fork);
  const double length = uniform(100.0, 300.0);
  const double lean = uniform(0.0, 20.0) * kDegToRad;
  const double lean_direction = uniform(0.0, 2.0 * kPi);
  ToolTruth tool;
  tool.name = "pin";
  tool.radius = uniform(0.5, 3.0);
  tool.tcp_in_flange =
      length * Eigen::Vector3d(std::sin(lean) * std::cos(lean_direction),
                               std::sin(lean) * std::sin(lean_direction), std::cos(lean));
  s.tools = {tool};
  SetStart(&s);
  return s;
}

Status FixedBeamCellOptions::Check() const {
  return OptionCheck("FixedBeamCellOptions")
      .AtLeast("latency_ms", latency_ms, 0.0)
      .AtLeast("jitter_ms", jitter_ms, 0.0)
      .AtLeast("path_mm", path_mm, 0.0)
      .Greater("approach_speed_mm_s", approach_speed_mm_s, 0.0)
      .AtLeast("settle_s", settle_s, 0.0);
}

StatusOr<std::unique_ptr<FixedBeamCell>> FixedBeamCell::Create(const Scenario& scenario,
                                                               const FixedBeamCellOptions& options,
                                                               std::mt19937_64* rng) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  if (scenario.sensor.has_travel)
    return Status::InvalidInput("a fixed-beam cell's sensor has no travel (its beams stay put)");
  if (scenario.sensor.NumBeams() < 1)
    return Status::InvalidInput("a fixed-beam cell needs at least one beam");
  if (scenario.tools.empty() || !(scenario.tools.front().radius > 0.0))
    return Status::InvalidInput("a fixed-beam cell needs a tool with a radius above 0");
  return std::unique_ptr<FixedBeamCell>(new FixedBeamCell(scenario, options, rng));
}

StatusOr<std::vector<Edge>> FixedBeamCell::Pass(const Pose& from, const Pose& to,
                                                double speed_mm_s) {
  const Eigen::Vector3d along = to.translation - from.translation;
  const double length = along.norm();
  if (!(length > 0.0) || !std::isfinite(length))
    return Status::InvalidInput("a pass needs a start and an end apart");
  if (!(speed_mm_s > 0.0) || !std::isfinite(speed_mm_s))
    return Status::InvalidInput("a pass needs a speed above 0 mm/s");
  if (RotationErrorDeg(from.rotation, to.rotation) > kMaxPassTurnDeg)
    return Status::InvalidInput("a pass keeps the flange's orientation");

  const ToolTruth& tool = scenario_.tools.front();
  const double reach = tool.radius + 0.5 * scenario_.sensor.beam_width;
  const Pose sensor_from_base = scenario_.base_from_sensor.Inverse();
  const Eigen::Vector3d unit = along / length;
  const Eigen::Vector3d tcp_offset = from.rotation * tool.tcp_in_flange;
  auto flange_at = [&](double s) -> Eigen::Vector3d { return from.translation + s * unit; };

  // Each beam: the capsule's distance from its line minus the reach, convex
  // along the path (the capsule translates), so at most one blocked interval.
  std::vector<Transition> transitions;
  for (int k = 0; k < scenario_.sensor.NumBeams(); ++k) {
    const BeamLine line = scenario_.sensor.Beam(k);
    auto miss = [&](double s) {
      const Eigen::Vector3d top = sensor_from_base * flange_at(s);
      const Eigen::Vector3d tcp = sensor_from_base * (flange_at(s) + tcp_offset);
      return LineToSegment(line.point, line.direction, tcp, top).distance - reach;
    };
    double entry = 0.0, exit = 0.0;
    if (!ConvexBlockedInterval(miss, 0.0, length, &entry, &exit)) continue;
    if (miss(0.0) > 0.0) transitions.push_back({entry, k, true});
    if (miss(length) > 0.0) transitions.push_back({exit, k, false});
  }
  std::sort(transitions.begin(), transitions.end(),
            [](const Transition& a, const Transition& b) { return a.s < b.s; });

  // The latches: late by the latency and the jitter, off by the path noise.
  const Eigen::Vector3d velocity = speed_mm_s * unit;
  std::vector<Edge> edges;
  for (const Transition& t : transitions) {
    double late_ms = options_.latency_ms;
    if (options_.jitter_ms > 0.0) late_ms += options_.jitter_ms * normal_(*rng_);
    Eigen::Vector3d latched = flange_at(t.s) + velocity * (late_ms * 1e-3);
    if (options_.path_mm > 0.0)
      for (int i = 0; i < 3; ++i) latched[i] += options_.path_mm * normal_(*rng_);
    Edge e;
    e.beam = t.beam;
    e.blocked = t.blocked;
    e.base_from_flange = Pose(from.rotation, latched);
    e.flange_velocity = velocity;
    edges.push_back(e);
  }

  if (moved_)
    elapsed_s_ += (from.translation - flange_position_).norm() / options_.approach_speed_mm_s;
  elapsed_s_ += options_.settle_s + length / speed_mm_s;
  flange_position_ = to.translation;
  moved_ = true;
  return edges;
}

void DeclarePathNoise(const FixedBeamCellOptions& cell, Session* session) {
  if (cell.path_mm > 0.0) session->robot = RobotNoise{cell.path_mm, 0.0};
}

Status SearchPattern::Check() const {
  const auto fail = [](const std::string& what) {
    return Status::InvalidInput("SearchPattern: " + what);
  };
  if (shanks_in_sensor.empty() || shanks_in_sensor.size() != spins_deg.size())
    return fail("one spin per shank direction, and at least one");
  for (const Eigen::Vector3d& shank : shanks_in_sensor)
    if (!(shank.norm() > 0.0)) return fail("a shank direction of length 0");
  if (depths_mm.empty() || offsets_mm.empty()) return fail("no depths or no offsets");
  if (speeds_mm_s.empty()) return fail("no speeds");
  for (double v : speeds_mm_s)
    if (!(v > 0.0)) return fail("a speed not above 0 mm/s");
  if (!(span_mm > 0.0)) return fail("span_mm not above 0");
  if (!(tip_travel_mm >= 0.0)) return fail("tip_travel_mm below 0");
  if (pass_direction_in_sensor &&
      !(pass_direction_in_sensor->cross(Eigen::Vector3d::UnitZ()).norm() > 0.0))
    return fail("the pass direction has no part across z of {S}");
  return Status::Ok();
}

Eigen::Vector3d ForkCentre(const SensorSpec& sensor) {
  const BeamLine a = sensor.Beam(0);
  if (sensor.NumBeams() < 2) return a.point;
  const BeamLine b = sensor.Beam(1);
  // Closest points a.point + s a.dir and b.point + t b.dir.
  const Eigen::Vector3d w = a.point - b.point;
  const double c = a.direction.dot(b.direction);
  const double denominator = 1.0 - c * c;
  if (denominator < 1e-12) return a.point;
  const double d = a.direction.dot(w), e = b.direction.dot(w);
  const double s = (c * e - d) / denominator, t = (e - c * d) / denominator;
  return 0.5 * (a.point + s * a.direction + b.point + t * b.direction);
}

Eigen::Vector3d ForkPassDirection(const SensorSpec& sensor) {
  const auto horizontal = [](const Eigen::Vector3d& v) {
    return Eigen::Vector3d(v.x(), v.y(), 0.0);
  };
  const Eigen::Vector3d a = horizontal(sensor.Beam(0).direction);
  Eigen::Vector3d along = a.normalized();
  if (sensor.NumBeams() >= 2) {
    Eigen::Vector3d b = horizontal(sensor.Beam(1).direction);
    if (a.dot(b) < 0.0) b = -b;
    if ((a.normalized() + b.normalized()).norm() > 1e-6 && a.cross(b).norm() > 1e-9)
      along = (a.normalized() + b.normalized()).normalized();
  }
  return Eigen::Vector3d::UnitZ().cross(along);
}

StatusOr<std::vector<PlannedPass>> SearchPatternPasses(const SearchPattern& pattern,
                                                       const SensorSpec& sensor,
                                                       const Pose& base_from_sensor,
                                                       const Eigen::Vector3d& tcp_in_flange) {
  BEAMCAL_RETURN_IF_ERROR(pattern.Check());
  if (sensor.NumBeams() < 1) return Status::InvalidInput("a search pattern needs a beam");
  const Eigen::Vector3d centre = ForkCentre(sensor);
  const Eigen::Vector3d down(0.0, 0.0, -1.0);
  const Eigen::Vector3d direction =
      pattern.pass_direction_in_sensor.value_or(ForkPassDirection(sensor));
  const Eigen::Vector3d ahead = (direction - direction.z() * Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d beside = Eigen::Vector3d::UnitZ().cross(ahead);

  std::vector<PlannedPass> passes;
  // One pass of the TCP from from_S to to_S (in {S}) at the rotation `rotation`.
  auto pass = [&](const Eigen::Quaterniond& rotation, const Eigen::Vector3d& from_S,
                  const Eigen::Vector3d& to_S, double speed, const char* stage) {
    PlannedPass p;
    p.from = FlangeForTcp(base_from_sensor, rotation, tcp_in_flange, from_S);
    p.to = FlangeForTcp(base_from_sensor, rotation, tcp_in_flange, to_S);
    p.speed_mm_s = speed;
    p.stage = stage;
    passes.push_back(std::move(p));
  };

  for (size_t i = 0; i < pattern.shanks_in_sensor.size(); ++i) {
    const Eigen::Quaterniond rotation =
        FlangePoseForTcp(base_from_sensor, tcp_in_flange, centre, pattern.shanks_in_sensor[i],
                         pattern.spins_deg[i] * kDegToRad)
            .rotation;
    for (double depth : pattern.depths_mm) {
      for (size_t j = 0; j < pattern.offsets_mm.size(); ++j) {
        const double speed = pattern.speeds_mm_s[j % pattern.speeds_mm_s.size()];
        const Eigen::Vector3d middle = centre + depth * down + pattern.offsets_mm[j] * beside;
        const Eigen::Vector3d a = middle - pattern.span_mm * ahead;
        const Eigen::Vector3d b = middle + pattern.span_mm * ahead;
        pass(rotation, a, b, speed, "cross");
        if (pattern.two_way) pass(rotation, b, a, speed, "cross");
      }
    }
    if (pattern.tip_travel_mm > 0.0) {
      const Eigen::Vector3d shank = pattern.shanks_in_sensor[i].normalized();
      pass(rotation, centre - pattern.tip_travel_mm * shank, centre + pattern.tip_travel_mm * shank,
           pattern.speeds_mm_s.front(), "tip");
    }
  }
  return passes;
}

std::optional<int> PassIndex(const std::string& id) {
  // At most 8 digits: no overflow of an int.
  if (id.size() < 2 || id.size() > 9 || id[0] != 'p' ||
      id.find_first_not_of("0123456789", 1) != std::string::npos)
    return std::nullopt;
  return std::stoi(id.substr(1));
}

Status RunPasses(const std::vector<PlannedPass>& passes, const std::string& tool, PassCell* cell,
                 Session* session, int first_index,
                 const std::function<Status(const Session&)>& after_pass) {
  for (size_t k = 0; k < passes.size(); ++k) {
    const PlannedPass& p = passes[k];
    const std::string id = "p" + std::to_string(first_index + static_cast<int>(k));
    const auto logged = [&](const Observation& o) { return o.id == id; };
    // Logged by the run this one resumes.
    if (std::any_of(session->observations.begin(), session->observations.end(), logged)) continue;
    StatusOr<std::vector<Edge>> edges = cell->Pass(p.from, p.to, p.speed_mm_s);
    if (!edges.ok()) return edges.status();
    if (!edges->empty()) {
      Observation o;
      o.id = id;
      o.tool = tool;
      o.stage = p.stage;
      o.has_flange = false;
      o.edges = std::move(*edges);
      o.base_from_flange = *o.edges.front().base_from_flange;
      session->observations.push_back(std::move(o));
    }
    if (after_pass) BEAMCAL_RETURN_IF_ERROR(after_pass(*session));
  }
  return Status::Ok();
}

StatusOr<Session> RunSearchPattern(const SearchPattern& pattern, FixedBeamCell* cell) {
  const Scenario& scenario = cell->scenario();
  const ToolTruth& tool = scenario.tools.front();
  StatusOr<std::vector<PlannedPass>> passes =
      SearchPatternPasses(pattern, scenario.sensor, scenario.base_from_sensor, tool.tcp_in_flange);
  if (!passes.ok()) return passes.status();
  Session session = scenario.SessionSkeleton();
  DeclarePathNoise(cell->options(), &session);
  BEAMCAL_RETURN_IF_ERROR(RunPasses(*passes, tool.name, cell, &session));
  return session;
}

}  // namespace beamcal
