#include "driver/protocol.h"

#include <algorithm>
#include <cmath>

#include "core/json_writer.h"

namespace beamcal {
namespace protocol {
namespace {

using json::Boolean;
using json::Context;
using json::Member;

Json EdgesJson(const std::vector<Edge>& edges) {
  Json out = Json::array();
  for (const Edge& e : edges) {
    Json edge{{"beam", e.beam}, {"blocked", e.blocked}, {"axes", json::AxesJson(e.axes)}};
    if (e.scan != ScanAxis::kUnknown) edge["scan"] = ScanAxisName(e.scan);
    out.push_back(edge);
  }
  return out;
}

Status ReadEdges(const Json& v, const std::string& path, const SensorSpec& sensor,
                 const Context& ctx, std::vector<Edge>* edges) {
  BEAMCAL_RETURN_IF_ERROR(json::ExpectType(v, Json::value_t::array, "an array", path, ctx));
  edges->resize(v.size());
  for (size_t i = 0; i < v.size(); ++i)
    BEAMCAL_RETURN_IF_ERROR(json::ReadEdge(v[i], json::Index(path, i), sensor, ctx, &(*edges)[i]));
  return Status::Ok();
}

Status ReadScanAxis(const Json& v, const std::string& path, const Context& ctx, ScanAxis* axis) {
  std::string name;
  BEAMCAL_RETURN_IF_ERROR(json::String(v, path, ctx, &name));
  for (const ScanAxis a : {ScanAxis::kX, ScanAxis::kY, ScanAxis::kZ, ScanAxis::kTheta})
    if (name == ScanAxisName(a)) {
      *axis = a;
      return Status::Ok();
    }
  return ctx.Error(path, "\"" + name + "\" is not one of x, y, z, theta");
}

}  // namespace

Json HelloRequest() { return Json{{"op", "hello"}, {"protocol", kName}, {"version", kVersion}}; }
Json MountRequest(const std::string& tool) { return Json{{"op", "mount"}, {"tool", tool}}; }
Json MoveRequest(const Pose& base_from_flange) {
  return Json{{"op", "move"}, {"flange", json::PoseJson(base_from_flange)}};
}
Json AxesRequest(const SensorAxes& q) { return Json{{"op", "axes"}, {"axes", json::AxesJson(q)}}; }
Json LocateRequestJson(const LocateRequest& r) {
  return Json{{"op", "locate"},
              {"expected_tcp_S",
               r.expected_tcp_in_sensor ? json::Vec(*r.expected_tcp_in_sensor) : Json(nullptr)},
              {"search_radius", r.search_radius_mm},
              {"search_height", r.search_height_mm},
              {"two_way", r.two_way}};
}
Json ScanRequest(ScanAxis axis, double to) {
  return Json{{"op", "scan"}, {"axis", ScanAxisName(axis)}, {"to", to}};
}
Json BeamsRequest() { return Json{{"op", "beams"}}; }
Json PassRequest(const Pose& from, const Pose& to, double speed_mm_s) {
  return Json{{"op", "pass"},
              {"from", json::PoseJson(from)},
              {"to", json::PoseJson(to)},
              {"speed", speed_mm_s}};
}
Json ByeRequest() { return Json{{"op", "bye"}}; }

Status ReadRequest(const Json& v, const SensorSpec& sensor, const Context& ctx, Request* r) {
  BEAMCAL_RETURN_IF_ERROR(json::ExpectObject(v, "", ctx));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "op", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(json::String(*m, "op", ctx, &r->op));
  if (r->op == "hello") {
    BEAMCAL_RETURN_IF_ERROR(Member(v, "protocol", true, "", ctx, &m));
    std::string name;
    BEAMCAL_RETURN_IF_ERROR(json::String(*m, "protocol", ctx, &name));
    if (name != kName) return ctx.Error("protocol", "\"" + name + "\" is not " + kName);
    BEAMCAL_RETURN_IF_ERROR(Member(v, "version", true, "", ctx, &m));
    if (!m->is_number_integer() || m->get<std::int64_t>() != kVersion)
      return ctx.Error("version", "this driver speaks version " + std::to_string(kVersion));
  } else if (r->op == "mount") {
    BEAMCAL_RETURN_IF_ERROR(Member(v, "tool", true, "", ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(json::String(*m, "tool", ctx, &r->tool));
  } else if (r->op == "move") {
    BEAMCAL_RETURN_IF_ERROR(Member(v, "flange", true, "", ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(json::ReadPose(*m, "flange", ctx, &r->flange));
  } else if (r->op == "axes") {
    BEAMCAL_RETURN_IF_ERROR(Member(v, "axes", true, "", ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(json::ReadAxes(*m, "axes", sensor.travel, ctx, &r->axes));
  } else if (r->op == "locate") {
    r->locate = LocateRequest();
    BEAMCAL_RETURN_IF_ERROR(Member(v, "expected_tcp_S", false, "", ctx, &m));
    if (m) {
      Eigen::Vector3d expected;
      BEAMCAL_RETURN_IF_ERROR(json::Vector3(*m, "expected_tcp_S", ctx, &expected));
      r->locate.expected_tcp_in_sensor = expected;
    }
    BEAMCAL_RETURN_IF_ERROR(Member(v, "search_radius", true, "", ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(
        json::PositiveNumber(*m, "search_radius", ctx, &r->locate.search_radius_mm));
    BEAMCAL_RETURN_IF_ERROR(Member(v, "search_height", true, "", ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(
        json::PositiveNumber(*m, "search_height", ctx, &r->locate.search_height_mm));
    BEAMCAL_RETURN_IF_ERROR(Member(v, "two_way", false, "", ctx, &m));
    if (m) BEAMCAL_RETURN_IF_ERROR(Boolean(*m, "two_way", ctx, &r->locate.two_way));
  } else if (r->op == "scan") {
    BEAMCAL_RETURN_IF_ERROR(Member(v, "axis", true, "", ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(ReadScanAxis(*m, "axis", ctx, &r->axis));
    BEAMCAL_RETURN_IF_ERROR(Member(v, "to", true, "", ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(json::Number(*m, "to", ctx, &r->to));
  } else if (r->op == "pass") {
    BEAMCAL_RETURN_IF_ERROR(Member(v, "from", true, "", ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(json::ReadPose(*m, "from", ctx, &r->pass_from));
    BEAMCAL_RETURN_IF_ERROR(Member(v, "to", true, "", ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(json::ReadPose(*m, "to", ctx, &r->pass_to));
    BEAMCAL_RETURN_IF_ERROR(Member(v, "speed", true, "", ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(json::PositiveNumber(*m, "speed", ctx, &r->speed_mm_s));
  } else if (r->op != "beams" && r->op != "bye") {
    return ctx.Error("op", "unknown operation \"" + r->op + "\"");
  }
  return Status::Ok();
}

Json OkAnswer() { return Json{{"ok", true}}; }
Json RefusalAnswer(const std::string& error, const std::string& message) {
  return Json{{"ok", false}, {"error", error}, {"message", message}};
}
Json HelloAnswer(const Hello& hello) {
  Json capabilities = Json::array();
  if (hello.locate) capabilities.push_back("locate");
  if (hello.scan) capabilities.push_back("scan");
  if (hello.pass) capabilities.push_back("pass");
  return Json{{"ok", true},
              {"flange", json::PoseJson(hello.flange)},
              {"tool", hello.tool ? Json(*hello.tool) : Json(nullptr)},
              {"capabilities", capabilities}};
}
Json MoveAnswer(const Pose& reached) {
  return Json{{"ok", true}, {"flange", json::PoseJson(reached)}};
}
Json AxesAnswer(const SensorAxes& q) { return Json{{"ok", true}, {"axes", json::AxesJson(q)}}; }
Json LocateAnswer(const LocateResult& located) {
  return Json{{"ok", true},
              {"tcp_S", json::Vec(located.tcp_in_sensor)},
              {"axes", json::AxesJson(located.axes)},
              {"edges", EdgesJson(located.edges)}};
}
Json ScanAnswer(const std::vector<Edge>& edges) {
  return Json{{"ok", true}, {"edges", EdgesJson(edges)}};
}
Json BeamsAnswer(const std::vector<bool>& blocked) {
  return Json{{"ok", true}, {"blocked", blocked}};
}
Json PassAnswer(const std::vector<Edge>& edges) {
  Json out = Json::array();
  for (const Edge& e : edges) {
    Json edge{{"beam", e.beam}, {"blocked", e.blocked}};
    if (e.base_from_flange) edge["flange"] = json::PoseJson(*e.base_from_flange);
    if (e.flange_velocity) edge["flange_velocity"] = json::Vec(*e.flange_velocity);
    out.push_back(edge);
  }
  return Json{{"ok", true}, {"edges", out}};
}

Status CheckOk(const Json& v, const Context& ctx) {
  BEAMCAL_RETURN_IF_ERROR(json::ExpectObject(v, "", ctx));
  const Json* ok;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "ok", true, "", ctx, &ok));
  bool worked = false;
  BEAMCAL_RETURN_IF_ERROR(Boolean(*ok, "ok", ctx, &worked));
  if (worked) return Status::Ok();
  // A refusal: what the driver says, whatever its shape.
  std::string what = "refused";
  const auto error = v.find("error");
  if (error != v.end() && error->is_string()) what += " (" + error->get<std::string>() + ")";
  const auto message = v.find("message");
  if (message != v.end() && message->is_string()) what += ": " + message->get<std::string>();
  return Status::Failed(ctx.Error("", what).message());
}

Status ReadHello(const Json& v, const std::vector<Tool>& tools, const Context& ctx, Hello* hello) {
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "flange", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(json::ReadPose(*m, "flange", ctx, &hello->flange));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "tool", false, "", ctx, &m));
  if (m) {
    std::string tool;
    BEAMCAL_RETURN_IF_ERROR(json::String(*m, "tool", ctx, &tool));
    bool known = false;
    for (const Tool& t : tools) known = known || t.name == tool;
    if (!known) return ctx.Error("tool", "\"" + tool + "\" is not a tool of the session");
    hello->tool = tool;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "capabilities", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(
      json::ExpectType(*m, Json::value_t::array, "an array", "capabilities", ctx));
  for (size_t i = 0; i < m->size(); ++i) {
    std::string c;
    BEAMCAL_RETURN_IF_ERROR(json::String((*m)[i], json::Index("capabilities", i), ctx, &c));
    // Capabilities beamcal does not know are allowed.
    hello->locate = hello->locate || c == "locate";
    hello->scan = hello->scan || c == "scan";
    hello->pass = hello->pass || c == "pass";
  }
  if (!hello->locate && !hello->scan && !hello->pass)
    return ctx.Error("capabilities",
                     "offers neither \"locate\" nor \"scan\" nor \"pass\": beamcal cannot "
                     "measure the TCP");
  return Status::Ok();
}

Status ReadMoved(const Json& v, const Context& ctx, Pose* reached) {
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "flange", true, "", ctx, &m));
  return json::ReadPose(*m, "flange", ctx, reached);
}

Status ReadAxesAnswer(const Json& v, const SensorSpec& sensor, const Context& ctx, SensorAxes* q) {
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "axes", true, "", ctx, &m));
  return json::ReadAxes(*m, "axes", sensor.travel, ctx, q);
}

Status ReadLocated(const Json& v, const SensorSpec& sensor, const Context& ctx,
                   LocateResult* located) {
  *located = LocateResult();
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "axes", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(json::ReadAxes(*m, "axes", sensor.travel, ctx, &located->axes));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "tcp_S", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(json::Vector3(*m, "tcp_S", ctx, &located->tcp_in_sensor));
  const Eigen::Vector3d& tcp = located->tcp_in_sensor;
  const SensorAxes& q = located->axes;
  const double radius = 0.5 * sensor.sensing_diameter;
  const double planar = std::hypot(tcp.x() - q.x, tcp.y() - q.y);
  if (planar > radius || std::abs(tcp.z() - q.z) > radius)
    return ctx.Error("tcp_S", "(" + json::FormatNumber(tcp.x()) + ", " +
                                  json::FormatNumber(tcp.y()) + ", " + json::FormatNumber(tcp.z()) +
                                  ") is outside the sensor: more than the sensing radius " +
                                  json::FormatNumber(radius) +
                                  " mm from the beam crossing at the answer's axes (mm expected)");
  BEAMCAL_RETURN_IF_ERROR(Member(v, "edges", false, "", ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(ReadEdges(*m, "edges", sensor, ctx, &located->edges));
  return Status::Ok();
}

Status ReadScanned(const Json& v, const SensorSpec& sensor, const Context& ctx,
                   std::vector<Edge>* edges) {
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "edges", true, "", ctx, &m));
  return ReadEdges(*m, "edges", sensor, ctx, edges);
}

Status ReadBeams(const Json& v, const SensorSpec& sensor, const Context& ctx,
                 std::vector<bool>* blocked) {
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "blocked", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(json::ExpectType(*m, Json::value_t::array, "an array", "blocked", ctx));
  if (m->size() != static_cast<size_t>(sensor.NumBeams()))
    return ctx.Error("blocked", "has " + std::to_string(m->size()) + " states; the sensor has " +
                                    std::to_string(sensor.NumBeams()) + " beams");
  blocked->resize(m->size());
  for (size_t i = 0; i < m->size(); ++i) {
    bool b = false;
    BEAMCAL_RETURN_IF_ERROR(Boolean((*m)[i], json::Index("blocked", i), ctx, &b));
    (*blocked)[i] = b;
  }
  return Status::Ok();
}

namespace {

// A convex tool on a straight pass blocks a beam over one interval of the
// path: per beam the edges are [blocked], [clear] (a pass that starts
// blocked) or [blocked, clear], nothing after a clear one.
Status CheckBeamSequence(const Edge& e, const std::string& path, const Context& ctx,
                         std::vector<int>* last_state) {
  int& last = (*last_state)[e.beam];  // -1: none yet; 1 blocked; 0 clear.
  if (last == 0)
    return ctx.Error(json::Join(path, "blocked"),
                     "beam " + std::to_string(e.beam) +
                         " was cleared earlier on this pass: a straight pass blocks a beam over "
                         "one stretch of it (blocked, then clear)");
  if (last == 1 && e.blocked)
    return ctx.Error(json::Join(path, "blocked"),
                     "beam " + std::to_string(e.beam) + " became blocked twice in a row");
  last = static_cast<int>(e.blocked);
  return Status::Ok();
}

// The latched velocity is the commanded move's (kPassVelocityAngleDeg,
// kPassSpeedRange); without one the commanded velocity is the edge's.
Status CheckPassVelocity(const Eigen::Vector3d& along, double speed_mm_s, const std::string& path,
                         const Context& ctx, Edge* e) {
  const Eigen::Vector3d commanded =
      along.norm() > 0.0 ? Eigen::Vector3d(speed_mm_s * along.normalized()) : along;
  if (!e->flange_velocity) {
    e->flange_velocity = commanded;
    return Status::Ok();
  }
  const Eigen::Vector3d& v = *e->flange_velocity;
  const double speed = v.norm();
  const double cos_angle = speed > 0.0 ? v.dot(commanded) / (speed * speed_mm_s) : -1.0;
  if (!(speed >= kPassSpeedRange[0] * speed_mm_s && speed <= kPassSpeedRange[1] * speed_mm_s &&
        cos_angle >= std::cos(kPassVelocityAngleDeg * kDegToRad)))
    return ctx.Error(
        json::Join(path, "flange_velocity"),
        json::FormatNumber(speed) + " mm/s at " +
            json::FormatNumber(std::acos(std::clamp(cos_angle, -1.0, 1.0)) / kDegToRad) +
            " deg from the commanded " + json::FormatNumber(speed_mm_s) +
            " mm/s along the pass: not this pass's velocity (at most " +
            json::FormatNumber(kPassVelocityAngleDeg) + " deg off, " +
            json::FormatNumber(kPassSpeedRange[0]) + "-" + json::FormatNumber(kPassSpeedRange[1]) +
            " times its speed)");
  return Status::Ok();
}

}  // namespace

Status ReadPassed(const Json& v, const SensorSpec& sensor, const Pose& from, const Pose& to,
                  double speed_mm_s, const Context& ctx, std::vector<Edge>* edges) {
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "edges", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(json::ExpectType(*m, Json::value_t::array, "an array", "edges", ctx));
  const size_t most = 2 * static_cast<size_t>(sensor.NumBeams());
  if (m->size() > most)
    return ctx.Error("edges", std::to_string(m->size()) + " transitions on one straight pass: at " +
                                  "most " + std::to_string(most) +
                                  " (each beam blocked and cleared once)");
  const Eigen::Vector3d start = from.translation;
  const Eigen::Vector3d along = to.translation - from.translation;
  const double tolerance = kPassSlackMm + kPassLateS * speed_mm_s;
  std::vector<int> last_state(sensor.NumBeams(), -1);  // -1: none yet.
  edges->assign(m->size(), Edge());
  for (size_t i = 0; i < m->size(); ++i) {
    const std::string path = json::Index("edges", i);
    Edge& e = (*edges)[i];
    BEAMCAL_RETURN_IF_ERROR(json::ReadEdge((*m)[i], path, sensor, ctx, &e));
    if (!e.base_from_flange)
      return ctx.Error(json::Join(path, "flange"),
                       "missing: a pass latches the flange pose at every transition");
    BEAMCAL_RETURN_IF_ERROR(CheckBeamSequence(e, path, ctx, &last_state));
    BEAMCAL_RETURN_IF_ERROR(CheckPassVelocity(along, speed_mm_s, path, ctx, &e));
    const Pose& latched = *e.base_from_flange;
    const double turn = RotationErrorDeg(latched.rotation, from.rotation);
    if (turn > kPassTurnToleranceDeg)
      return ctx.Error(json::Join(path, "flange"),
                       "turned " + json::FormatNumber(turn) +
                           " deg from the commanded orientation (a pass keeps it; at most " +
                           json::FormatNumber(kPassTurnToleranceDeg) + " deg)");
    // The distance from the commanded segment.
    const double length2 = along.squaredNorm();
    const double s = length2 > 0.0
                         ? std::clamp((latched.translation - start).dot(along) / length2, 0.0, 1.0)
                         : 0.0;
    const double off = (latched.translation - (start + s * along)).norm();
    if (off > tolerance)
      return ctx.Error(json::Join(path, "flange"),
                       "is " + json::FormatNumber(off) +
                           " mm off the commanded straight path (at most " +
                           json::FormatNumber(tolerance) + " mm at " +
                           json::FormatNumber(speed_mm_s) + " mm/s)");
  }
  return Status::Ok();
}

}  // namespace protocol
}  // namespace beamcal
