#include "core/session_io.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <unordered_map>
#include <unordered_set>

#include "core/file_util.h"
#include "core/json_document.h"
#include "core/json_reader.h"
#include "core/json_writer.h"

namespace beamcal {
namespace {

// How far beyond the sensing circle and the z travel a located TCP may lie
// (mm, besides the ball's radius and 5 sigma): rounding in a driver's report.
constexpr double kVisibilityMarginMm = 1.0;
// Longer than any beam signal's latency (ms): a unit mistake.
constexpr double kMaxLatencyMs = 1000.0;
// A beam direction shorter than this is no direction.
constexpr double kMinBeamDirNorm = 1e-9;

using json::AxesJson;
using json::CheckHeader;
using json::Context;
using json::DocumentSax;
using json::ExpectObject;
using json::ExpectType;
using json::FormatNumber;
using json::Index;
using json::Join;
using json::Json;
using json::JsonSource;
using json::Member;
using json::NonNegativeNumber;
using json::Number;
using json::Numbers;
using json::PoseJson;
using json::PositiveNumber;
using json::ReadAxes;
using json::ReadEdge;
using json::ReadPose;
using json::Required;
using json::Sigma;
using json::String;
using json::UnknownKeys;
using json::Vec;
using json::Vector3;

// sensor.beams: general beam lines in {R}, in place of beams_deg.
Status ReadBeamLines(const Json& v, bool has_beams_deg, const Context& ctx, SensorSpec* sensor) {
  const std::string path = Join("sensor", "beams");
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "beams", false, "sensor", ctx, &m));
  sensor->beams.clear();
  if (!m) return Status::Ok();
  if (has_beams_deg)
    return ctx.Error(path, "sensor.beams_deg is given too: give the beams one way only");
  if (!m->is_array() || m->empty() || m->size() > 8)
    return ctx.Error(path, "expected an array of 1 to 8 beam lines");
  sensor->beams.resize(m->size());
  for (size_t i = 0; i < m->size(); ++i) {
    const std::string beam_path = Index(path, i);
    const Json& beam = (*m)[i];
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(beam, beam_path, ctx));
    ctx.CheckKeys(beam, beam_path, {"point", "dir"});
    BeamLine& line = sensor->beams[i];
    const Json* f;
    BEAMCAL_RETURN_IF_ERROR(Member(beam, "point", true, beam_path, ctx, &f));
    BEAMCAL_RETURN_IF_ERROR(Vector3(*f, Join(beam_path, "point"), ctx, &line.point));
    BEAMCAL_RETURN_IF_ERROR(Member(beam, "dir", true, beam_path, ctx, &f));
    BEAMCAL_RETURN_IF_ERROR(Vector3(*f, Join(beam_path, "dir"), ctx, &line.direction));
    // Any length is a direction, but not zero (or so short that its
    // direction is rounding).
    if (!(line.direction.norm() > kMinBeamDirNorm))
      return ctx.Error(Join(beam_path, "dir"), "has zero length: a beam needs a direction");
    line.direction.normalize();
  }
  return Status::Ok();
}

Status ReadSensor(const Json& v, const Context& ctx, SensorSpec* sensor) {
  const std::string path = "sensor";
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  ctx.CheckKeys(v, path,
                {"beams_deg", "beams", "beam_width", "sensing_diameter", "travel", "sigma_tcp",
                 "sigma_tcp_xyz", "sigma_edge", "latency_ms"});
  const Json* m;
  // Only edges need the beams: a session of located TCPs may leave them out
  // (beams_deg is then empty, and an edge is refused).
  BEAMCAL_RETURN_IF_ERROR(Member(v, "beams_deg", false, path, ctx, &m));
  sensor->beams_deg.clear();
  if (m) {
    const std::string beams_path = Join(path, "beams_deg");
    if (!m->is_array() || m->empty() || m->size() > 8)
      return ctx.Error(beams_path, "expected an array of 1 to 8 beam directions");
    sensor->beams_deg.assign(m->size(), 0.0);
    for (size_t i = 0; i < m->size(); ++i)
      BEAMCAL_RETURN_IF_ERROR(Number((*m)[i], Index(beams_path, i), ctx, &sensor->beams_deg[i]));
  }
  BEAMCAL_RETURN_IF_ERROR(ReadBeamLines(v, m != nullptr, ctx, sensor));

  BEAMCAL_RETURN_IF_ERROR(Member(v, "beam_width", false, path, ctx, &m));
  if (m)
    BEAMCAL_RETURN_IF_ERROR(
        NonNegativeNumber(*m, Join(path, "beam_width"), ctx, &sensor->beam_width));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sensing_diameter", false, path, ctx, &m));
  if (m)
    BEAMCAL_RETURN_IF_ERROR(
        PositiveNumber(*m, Join(path, "sensing_diameter"), ctx, &sensor->sensing_diameter));

  BEAMCAL_RETURN_IF_ERROR(Member(v, "travel", false, path, ctx, &m));
  sensor->has_travel = m != nullptr;
  if (m) {
    const std::string travel_path = Join(path, "travel");
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, travel_path, ctx));
    ctx.CheckKeys(*m, travel_path, {"x", "y", "z", "theta_deg"});
    const struct {
      const char* key;
      AxisRange* range;
    } axes[] = {{"x", &sensor->travel.x},
                {"y", &sensor->travel.y},
                {"z", &sensor->travel.z},
                {"theta_deg", &sensor->travel.theta_deg}};
    for (const auto& a : axes) {
      const Json* r;
      BEAMCAL_RETURN_IF_ERROR(Member(*m, a.key, false, travel_path, ctx, &r));
      if (!r) continue;
      double limits[2];
      const std::string axis_path = Join(travel_path, a.key);
      BEAMCAL_RETURN_IF_ERROR(Numbers(*r, 2, axis_path, ctx, limits));
      if (!(limits[0] < limits[1]))
        return ctx.Error(axis_path, "min " + FormatNumber(limits[0]) + " is not below max " +
                                        FormatNumber(limits[1]));
      *a.range = AxisRange{limits[0], limits[1]};
    }
  }

  BEAMCAL_RETURN_IF_ERROR(Member(v, "sigma_tcp", false, path, ctx, &m));
  if (m) {
    double s;
    BEAMCAL_RETURN_IF_ERROR(Sigma(*m, Join(path, "sigma_tcp"), ctx, &s));
    sensor->sigma_tcp = s;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sigma_tcp_xyz", false, path, ctx, &m));
  if (m) {
    Eigen::Vector3d s;
    BEAMCAL_RETURN_IF_ERROR(Numbers(*m, 3, Join(path, "sigma_tcp_xyz"), ctx, s.data(), Sigma));
    sensor->sigma_tcp_xyz = s;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sigma_edge", false, path, ctx, &m));
  if (m) {
    double s;
    BEAMCAL_RETURN_IF_ERROR(Sigma(*m, Join(path, "sigma_edge"), ctx, &s));
    sensor->sigma_edge = s;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "latency_ms", false, path, ctx, &m));
  if (m) {
    double latency;
    const std::string latency_path = Join(path, "latency_ms");
    BEAMCAL_RETURN_IF_ERROR(Number(*m, latency_path, ctx, &latency));
    if (std::abs(latency) > kMaxLatencyMs)
      return ctx.Error(latency_path, FormatNumber(latency) +
                                         " ms is no beam signal's latency (at most " +
                                         FormatNumber(kMaxLatencyMs) + " ms): is it in ms?");
    sensor->latency_ms = latency;
  }
  return Status::Ok();
}

Status ReadTools(const Json& v, const Context& ctx, size_t max_tools, std::vector<Tool>* tools) {
  const std::string path = "tools";
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  if (v.empty()) return ctx.Error(path, "no tools: name at least one");
  if (v.size() > max_tools)
    return ctx.Error(path, std::to_string(v.size()) + " tools; a session may name at most " +
                               std::to_string(max_tools));
  for (const auto& [name, spec] : v.items()) {
    const std::string tool_path = Join(path, name);
    if (name.empty()) return ctx.Error(path, "a tool has an empty name");
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(spec, tool_path, ctx));
    ctx.CheckKeys(spec, tool_path, {"radius", "offset"});
    Tool tool;
    tool.name = name;
    const Json* m;
    BEAMCAL_RETURN_IF_ERROR(Member(spec, "radius", false, tool_path, ctx, &m));
    if (m)
      BEAMCAL_RETURN_IF_ERROR(NonNegativeNumber(*m, Join(tool_path, "radius"), ctx, &tool.radius));
    BEAMCAL_RETURN_IF_ERROR(Member(spec, "offset", false, tool_path, ctx, &m));
    if (m) {
      Eigen::Vector3d offset;
      BEAMCAL_RETURN_IF_ERROR(Vector3(*m, Join(tool_path, "offset"), ctx, &offset));
      tool.offset = offset;
    }
    tools->push_back(tool);
  }
  return Status::Ok();
}

Status ReadPriors(const Json& v, const Context& ctx, Priors* priors) {
  const std::string path = "priors";
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  ctx.CheckKeys(v, path, {"sensor_height"});
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sensor_height", false, path, ctx, &m));
  if (m) {
    const std::string p = Join(path, "sensor_height");
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, p, ctx));
    ctx.CheckKeys(*m, p, {"value", "sigma"});
    HeightPrior prior;
    const Json* f;
    BEAMCAL_RETURN_IF_ERROR(Member(*m, "value", true, p, ctx, &f));
    BEAMCAL_RETURN_IF_ERROR(Number(*f, Join(p, "value"), ctx, &prior.value));
    BEAMCAL_RETURN_IF_ERROR(Member(*m, "sigma", true, p, ctx, &f));
    BEAMCAL_RETURN_IF_ERROR(Sigma(*f, Join(p, "sigma"), ctx, &prior.sigma));
    priors->sensor_height = prior;
  }
  return Status::Ok();
}

// `robot: {sigma_p, sigma_rot_deg}`, both required, each 0 (exact) or a
// plausible repeatability.
Status ReadRobot(const Json& v, const std::string& path, const Context& ctx, RobotNoise* robot) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  ctx.CheckKeys(v, path, {"sigma_p", "sigma_rot_deg"});
  const std::string p_path = Join(path, "sigma_p"), rot_path = Join(path, "sigma_rot_deg");
  BEAMCAL_RETURN_IF_ERROR(Required(v, "sigma_p", path, ctx, NonNegativeNumber, &robot->sigma_p));
  BEAMCAL_RETURN_IF_ERROR(
      Required(v, "sigma_rot_deg", path, ctx, NonNegativeNumber, &robot->sigma_rot_deg));
  const double p = robot->sigma_p, rot = robot->sigma_rot_deg;
  if (p > 0.0 && p < RobotNoise::kMinSigmaMm)
    return ctx.Error(p_path, FormatNumber(p) +
                                 " mm is below any robot's repeatability: is it in metres? "
                                 "sigma_p is in mm (0.02 mm is 2e-05 m)");
  if (p > RobotNoise::kMaxSigmaMm)
    return ctx.Error(p_path, FormatNumber(p) + " mm is not a repeatability (at most " +
                                 FormatNumber(RobotNoise::kMaxSigmaMm) +
                                 " mm): is it in micrometres? sigma_p is in mm");
  if (rot > 0.0 && rot < RobotNoise::kMinSigmaDeg)
    return ctx.Error(rot_path, FormatNumber(rot) +
                                   " deg is below any robot's repeatability: is it in radians? "
                                   "sigma_rot_deg is in degrees (" +
                                   FormatNumber(rot * kRadToDeg) + " deg if radians)");
  if (rot > RobotNoise::kMaxSigmaDeg)
    return ctx.Error(rot_path, FormatNumber(rot) + " deg is not a repeatability (at most " +
                                   FormatNumber(RobotNoise::kMaxSigmaDeg) + " deg)");
  return Status::Ok();
}

// A located TCP the sensor could have seen: horizontally within the sensing
// radius of the beam crossing (at the observation's axes, or anywhere in the
// travel), vertically within the z travel widened by the ball's radius and
// the located TCP's noise. Farther is not an outlier but a wrong number (a
// frame or unit mistake), refused before it can pull the estimate.
Status CheckVisible(const Observation& obs, const Session& session, const Context& ctx) {
  const SensorSpec& sensor = session.sensor;
  const Eigen::Vector3d& tcp = *obs.tcp_in_sensor;
  const Tool* tool = session.FindTool(obs.tool);
  const std::optional<Eigen::Vector3d> sigma = sensor.TcpSigma();
  const double margin = (tool ? tool->radius : 0.0) +
                        std::max(kVisibilityMarginMm, 5.0 * (sigma ? sigma->maxCoeff() : 0.0));
  const double reach = 0.5 * sensor.sensing_diameter + margin;
  // Horizontal distance to the nearest beam crossing the sensor can reach.
  Eigen::Vector2d nearest;
  std::string from;
  if (obs.axes) {
    nearest = Eigen::Vector2d(obs.axes->x, obs.axes->y);
    from = "the beam crossing at its axes";
  } else {
    nearest = Eigen::Vector2d(std::clamp(tcp.x(), sensor.travel.x.min, sensor.travel.x.max),
                              std::clamp(tcp.y(), sensor.travel.y.min, sensor.travel.y.max));
    from = "the travel";
  }
  const double distance = (tcp.head<2>() - nearest).norm();
  const auto vector = [](const Eigen::Vector3d& v) {
    return "[" + FormatNumber(v.x()) + ", " + FormatNumber(v.y()) + ", " + FormatNumber(v.z()) +
           "]";
  };
  if (distance > reach)
    return ctx.Error("tcp_S", vector(tcp) + " is " + FormatNumber(distance) + " mm from " + from +
                                  " in x-y: outside what the sensor can see (sensing radius " +
                                  FormatNumber(0.5 * sensor.sensing_diameter) +
                                  " mm); is it in {S}, in mm?");
  const AxisRange& z = sensor.travel.z;
  if (tcp.z() < z.min - margin || tcp.z() > z.max + margin)
    return ctx.Error("tcp_S", vector(tcp) +
                                  ": z is outside what the sensor can see (the beam "
                                  "plane's travel [" +
                                  FormatNumber(z.min) + ", " + FormatNumber(z.max) + "] mm +- " +
                                  FormatNumber(margin) + "); is it in {S}, in mm?");
  return Status::Ok();
}

// An observation needs its own flange pose unless every edge latched one
// (and it has no located TCP, which is at the observation's flange). Without
// one it holds the first edge's (Observation::has_flange).
Status CheckFlange(const Context* ctx, Observation* obs) {
  if (obs->has_flange) return Status::Ok();
  if (obs->tcp_in_sensor)
    return ctx->Error("flange", "missing: a located tcp_S needs the flange pose it was located at");
  for (size_t i = 0; i < obs->edges.size(); ++i)
    if (!obs->edges[i].base_from_flange)
      return ctx->Error("flange", "missing, and edges[" + std::to_string(i) +
                                      "] has no flange of its own: give one or the other");
  obs->base_from_flange = *obs->edges.front().base_from_flange;
  return Status::Ok();
}

// Tool names, for lookups that stay fast with many tools.
using ToolNames = std::unordered_set<std::string>;

Status ReadObservation(const Json& v, const Session& session, const ToolNames& tools, Context* ctx,
                       Observation* obs) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, "", *ctx));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "id", true, "", *ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(String(*m, "id", *ctx, &obs->id));
  if (obs->id.empty()) return ctx->Error("id", "is empty");
  ctx->scope += " (id " + Json(obs->id).dump() + ")";
  ctx->CheckKeys(v, "", {"id", "tool", "stage", "flange", "axes", "tcp_S", "edges", "robot"});

  BEAMCAL_RETURN_IF_ERROR(Member(v, "tool", false, "", *ctx, &m));
  if (m) {
    BEAMCAL_RETURN_IF_ERROR(String(*m, "tool", *ctx, &obs->tool));
    if (!tools.count(obs->tool))
      return ctx->Error("tool", "unknown tool \"" + obs->tool + "\" (not under \"tools\")");
  } else if (session.tools.size() == 1) {
    obs->tool = session.tools[0].name;
  } else {
    return ctx->Error(
        "tool", "missing (the session has " + std::to_string(session.tools.size()) + " tools)");
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "stage", false, "", *ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(String(*m, "stage", *ctx, &obs->stage));

  BEAMCAL_RETURN_IF_ERROR(Member(v, "flange", false, "", *ctx, &m));
  obs->has_flange = m != nullptr;
  if (m) BEAMCAL_RETURN_IF_ERROR(ReadPose(*m, "flange", *ctx, &obs->base_from_flange));

  BEAMCAL_RETURN_IF_ERROR(Member(v, "axes", false, "", *ctx, &m));
  if (m) {
    SensorAxes axes;
    BEAMCAL_RETURN_IF_ERROR(ReadAxes(*m, "axes", session.sensor.travel, *ctx, &axes));
    obs->axes = axes;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "tcp_S", false, "", *ctx, &m));
  if (m) {
    Eigen::Vector3d tcp;
    BEAMCAL_RETURN_IF_ERROR(Vector3(*m, "tcp_S", *ctx, &tcp));
    obs->tcp_in_sensor = tcp;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "edges", false, "", *ctx, &m));
  if (m) {
    BEAMCAL_RETURN_IF_ERROR(ExpectType(*m, Json::value_t::array, "an array", "edges", *ctx));
    obs->edges.resize(m->size());
    for (size_t i = 0; i < m->size(); ++i)
      BEAMCAL_RETURN_IF_ERROR(
          ReadEdge((*m)[i], Index("edges", i), session.sensor, *ctx, &obs->edges[i]));
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "robot", false, "", *ctx, &m));
  if (m) {
    RobotNoise robot;
    BEAMCAL_RETURN_IF_ERROR(ReadRobot(*m, "robot", *ctx, &robot));
    obs->robot = robot;
  }
  if (!obs->tcp_in_sensor && obs->edges.empty())
    return ctx->Error("", "has neither tcp_S nor edges: nothing was measured");
  BEAMCAL_RETURN_IF_ERROR(CheckFlange(ctx, obs));
  if (obs->tcp_in_sensor) BEAMCAL_RETURN_IF_ERROR(CheckVisible(*obs, session, *ctx));
  return Status::Ok();
}

// {NAME: [x, y, z], ...}: an offset in {F}, mm, per tool the session
// declares (truth.tools, nominal.tools).
Status ReadToolOffsets(const Json& v, const std::string& path, const ToolNames& tools,
                       const Context& ctx,
                       std::vector<std::pair<std::string, Eigen::Vector3d>>* offsets) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  for (const auto& [name, value] : v.items()) {
    if (!tools.count(name))
      return ctx.Error(Join(path, name), "unknown tool (not under \"tools\")");
    Eigen::Vector3d t;
    BEAMCAL_RETURN_IF_ERROR(Vector3(value, Join(path, name), ctx, &t));
    offsets->emplace_back(name, t);
  }
  return Status::Ok();
}

Status ReadTruth(const Json& v, const ToolNames& tools, const Context& ctx, Session* session) {
  const std::string path = "truth";
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  ctx.CheckKeys(v, path, {"sensor", "tools"});
  Truth truth;
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sensor", true, path, ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ReadPose(*m, Join(path, "sensor"), ctx, &truth.base_from_sensor));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "tools", false, path, ctx, &m));
  if (m)
    BEAMCAL_RETURN_IF_ERROR(
        ReadToolOffsets(*m, Join(path, "tools"), tools, ctx, &truth.tcp_in_flange));
  session->truth = truth;
  return Status::Ok();
}

// nominal: {"sensor": POSE, "tools": {NAME: [x, y, z]}}, both optional.
Status ReadNominal(const Json& v, const ToolNames& tools, const Context& ctx, Session* session) {
  const std::string path = "nominal";
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  ctx.CheckKeys(v, path, {"sensor", "tools"});
  Nominal nominal;
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sensor", false, path, ctx, &m));
  if (m) {
    Pose pose;
    BEAMCAL_RETURN_IF_ERROR(ReadPose(*m, Join(path, "sensor"), ctx, &pose));
    nominal.base_from_sensor = pose;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "tools", false, path, ctx, &m));
  if (m)
    BEAMCAL_RETURN_IF_ERROR(
        ReadToolOffsets(*m, Join(path, "tools"), tools, ctx, &nominal.tcp_in_flange));
  session->nominal = nominal;
  return Status::Ok();
}

StatusOr<Session> ParseSessionFrom(const JsonSource& source, const std::string& name,
                                   const ReadOptions& options) {
  UnknownKeys unknown;
  Context ctx(name);
  ctx.unknown = &unknown;
  Session session;
  ToolNames tool_names;
  std::unordered_map<std::string, size_t> index_of_id;

  // The header, sensor and tools, checked once: when the observations begin
  // (if they came first) or after the pass.
  std::optional<Status> head;
  auto read_head = [&](const Json& doc) {
    if (!head) {
      head = [&]() -> Status {
        BEAMCAL_RETURN_IF_ERROR(CheckHeader(doc, "beamcal-session", ctx));
        const Json* m;
        BEAMCAL_RETURN_IF_ERROR(Member(doc, "sensor", true, "", ctx, &m));
        BEAMCAL_RETURN_IF_ERROR(ReadSensor(*m, ctx, &session.sensor));
        BEAMCAL_RETURN_IF_ERROR(Member(doc, "tools", true, "", ctx, &m));
        BEAMCAL_RETURN_IF_ERROR(ReadTools(*m, ctx, options.max_tools, &session.tools));
        for (const Tool& t : session.tools) tool_names.insert(t.name);
        return Status::Ok();
      }();
    }
    return *head;
  };
  DocumentSax* pass = nullptr;
  DocumentSax::Observations observations;
  observations.begin = [&]() {
    const Json& doc = pass->header();
    // Observations before the header is complete wait for a second pass.
    for (const char* key : {"format", "version", "sensor", "tools"})
      if (doc.find(key) == doc.end()) return false;
    return read_head(doc).ok();
  };
  observations.read = [&](size_t i, const Json& value) -> Status {
    Context obs_ctx(name, Index("observations", i));
    obs_ctx.scope_place = "observations[]";
    obs_ctx.unknown = &unknown;
    Observation obs;
    BEAMCAL_RETURN_IF_ERROR(ReadObservation(value, session, tool_names, &obs_ctx, &obs));
    const auto [it, inserted] = index_of_id.emplace(obs.id, i);
    if (!inserted)
      return obs_ctx.Error("id", "duplicate of observations[" + std::to_string(it->second) + "]");
    session.observations.push_back(std::move(obs));
    return Status::Ok();
  };

  DocumentSax first(name, options, /*build_header=*/true, &observations);
  pass = &first;
  // Syntax and limits first, then the header, the observations, the truth.
  BEAMCAL_RETURN_IF_ERROR(source.Parse(name, &first));
  if (!first.root_is_object()) return ExpectObject(first.root(), "", ctx);
  const Json& doc = first.header();
  // All of the top level, also what follows the observations.
  ctx.CheckKeys(doc, "",
                {"format", "version", "sensor", "tools", "priors", "robot", "observations", "truth",
                 "nominal"});
  BEAMCAL_RETURN_IF_ERROR(read_head(doc));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "priors", false, "", ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(ReadPriors(*m, ctx, &session.priors));
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "robot", false, "", ctx, &m));
  if (m) {
    RobotNoise robot;
    BEAMCAL_RETURN_IF_ERROR(ReadRobot(*m, "robot", ctx, &robot));
    session.robot = robot;
  }
  // A JSON null counts as missing, like every optional field.
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "observations", !first.saw_observations(), "", ctx, &m));
  if (m) return ExpectType(*m, Json::value_t::array, "an array", "observations", ctx);
  if (!first.observation_error().ok()) return first.observation_error();
  if (!first.streamed()) {
    DocumentSax second(name, options, /*build_header=*/false, &observations);
    observations.begin = [] { return true; };
    pass = &second;
    BEAMCAL_RETURN_IF_ERROR(source.Parse(name, &second));
    if (!second.observation_error().ok()) return second.observation_error();
  }

  BEAMCAL_RETURN_IF_ERROR(Member(doc, "truth", false, "", ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(ReadTruth(*m, tool_names, ctx, &session));
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "nominal", false, "", ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(ReadNominal(*m, tool_names, ctx, &session));
  session.warnings = unknown.Warnings();
  return session;
}

}  // namespace

StatusOr<Session> ParseSession(const std::string& text, const std::string& name,
                               const ReadOptions& options) {
  if (text.empty()) return Status::InvalidInput(name + ": the file is empty");
  return ParseSessionFrom(JsonSource::Text(text), name, options);
}

StatusOr<Session> ReadSessionFile(const std::string& path, const ReadOptions& options) {
  const StatusOr<std::uintmax_t> size = InputFileSize(path, options.max_file_bytes);
  if (!size.ok()) return size.status();
  if (*size == 0) return Status::InvalidInput(path + ": the file is empty");
  return ParseSessionFrom(JsonSource::File(path), path, options);
}

StatusOr<std::string> SessionToJson(const Session& session) {
  const SensorSpec& s = session.sensor;
  Json sensor = Json::object();
  // beams replaces beams_deg (the reader refuses both at once).
  if (s.beams.empty() && !s.beams_deg.empty()) sensor["beams_deg"] = s.beams_deg;
  sensor["beam_width"] = s.beam_width;
  sensor["sensing_diameter"] = s.sensing_diameter;
  if (!s.beams.empty()) {
    Json beams = Json::array();
    for (const BeamLine& b : s.beams)
      beams.push_back(Json{{"point", Vec(b.point)}, {"dir", Vec(b.direction)}});
    sensor["beams"] = beams;
  }
  auto range = [](const AxisRange& r) { return Json::array({r.min, r.max}); };
  if (s.has_travel)
    sensor["travel"] = Json{{"x", range(s.travel.x)},
                            {"y", range(s.travel.y)},
                            {"z", range(s.travel.z)},
                            {"theta_deg", range(s.travel.theta_deg)}};
  if (s.latency_ms) sensor["latency_ms"] = *s.latency_ms;
  if (s.sigma_tcp) sensor["sigma_tcp"] = *s.sigma_tcp;
  if (s.sigma_tcp_xyz) sensor["sigma_tcp_xyz"] = Vec(*s.sigma_tcp_xyz);
  if (s.sigma_edge) sensor["sigma_edge"] = *s.sigma_edge;

  Json tools = Json::object();
  for (const Tool& t : session.tools) {
    Json tool{{"radius", t.radius}};
    if (t.offset) tool["offset"] = Vec(*t.offset);
    tools[t.name] = tool;
  }
  Json doc{{"format", "beamcal-session"}, {"version", 1}, {"sensor", sensor}, {"tools", tools}};
  if (session.priors.sensor_height) {
    doc["priors"] = Json{{"sensor_height",
                          {{"value", session.priors.sensor_height->value},
                           {"sigma", session.priors.sensor_height->sigma}}}};
  }
  const auto robot_json = [](const RobotNoise& r) {
    return Json{{"sigma_p", r.sigma_p}, {"sigma_rot_deg", r.sigma_rot_deg}};
  };
  if (session.robot) doc["robot"] = robot_json(*session.robot);
  if (session.nominal) {
    Json nominal = Json::object();
    if (session.nominal->base_from_sensor)
      nominal["sensor"] = PoseJson(*session.nominal->base_from_sensor);
    if (!session.nominal->tcp_in_flange.empty()) {
      Json tools = Json::object();
      for (const auto& [name, t] : session.nominal->tcp_in_flange) tools[name] = Vec(t);
      nominal["tools"] = tools;
    }
    doc["nominal"] = nominal;
  }
  Json observations = Json::array();
  for (const Observation& o : session.observations) {
    Json obs{{"id", o.id}, {"tool", o.tool}};
    if (!o.stage.empty()) obs["stage"] = o.stage;
    if (o.has_flange) obs["flange"] = PoseJson(o.base_from_flange);
    if (o.axes) obs["axes"] = AxesJson(*o.axes);
    if (o.tcp_in_sensor) obs["tcp_S"] = Vec(*o.tcp_in_sensor);
    if (!o.edges.empty()) {
      Json edges = Json::array();
      for (const Edge& e : o.edges) {
        Json edge{{"beam", e.beam}, {"blocked", e.blocked}};
        // Without travel, absent axes mean q = 0.
        if (s.has_travel || e.axes.Position() != Eigen::Vector3d::Zero() || e.axes.theta_deg != 0)
          edge["axes"] = AxesJson(e.axes);
        if (e.scan != ScanAxis::kUnknown) edge["scan"] = ScanAxisName(e.scan);
        if (e.base_from_flange) edge["flange"] = PoseJson(*e.base_from_flange);
        if (e.flange_velocity) edge["flange_velocity"] = Vec(*e.flange_velocity);
        edges.push_back(edge);
      }
      obs["edges"] = edges;
    }
    if (o.robot) obs["robot"] = robot_json(*o.robot);
    observations.push_back(obs);
  }
  doc["observations"] = observations;
  if (session.truth) {
    Json truth_tools = Json::object();
    for (const auto& [name, t] : session.truth->tcp_in_flange) truth_tools[name] = Vec(t);
    doc["truth"] =
        Json{{"sensor", PoseJson(session.truth->base_from_sensor)}, {"tools", truth_tools}};
  }
  return json::DumpFinite(doc);
}

Status WriteSessionFile(const Session& session, const std::string& path) {
  StatusOr<std::string> text = SessionToJson(session);
  if (!text.ok()) return text.status().WithPrefix(path);
  return WriteFileAtomically(path, *text);
}

}  // namespace beamcal
