#include "core/session_io.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

namespace beamcal {
namespace {

using Json = nlohmann::ordered_json;

constexpr double kQuaternionNormTolerance = 1e-6;

std::string FormatNumber(double v) {
  std::ostringstream s;
  s << std::setprecision(6) << v;
  return s.str();
}

// A norm near 1 needs enough digits to show how far it is from 1.
std::string FormatNorm(double norm) {
  std::ostringstream s;
  s << std::setprecision(std::abs(norm - 1.0) >= 1e-3 ? 3 : 10) << norm;
  return s.str();
}

std::string Join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}
std::string Index(const std::string& path, size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

// Where the reader is: the file, the observation (if any), and builds the
// messages of FORMAT.md from a field path.
struct Context {
  std::string file;
  std::string scope;

  Status Error(const std::string& path, const std::string& what) const {
    std::string m = file + ": ";
    if (!scope.empty()) m += scope + ": ";
    if (!path.empty()) m += path + ": ";
    return Status::InvalidInput(m + what);
  }
};

Status ExpectType(const Json& v, Json::value_t type, const char* what,
                  const std::string& path, const Context& ctx) {
  if (v.type() == type) return Status::Ok();
  return ctx.Error(path, std::string("expected ") + what + ", got " + v.type_name());
}

Status ExpectObject(const Json& v, const std::string& path, const Context& ctx) {
  return ExpectType(v, Json::value_t::object, "an object", path, ctx);
}

// Finds obj[key]; *out is null when absent. A present null counts as absent
// only for optional fields.
Status Member(const Json& obj, const char* key, bool required, const std::string& path,
              const Context& ctx, const Json** out) {
  *out = nullptr;
  const auto it = obj.find(key);
  if (it == obj.end() || it->is_null()) {
    if (required) return ctx.Error(Join(path, key), "missing");
    return Status::Ok();
  }
  *out = &*it;
  return Status::Ok();
}

Status Number(const Json& v, const std::string& path, const Context& ctx, double* out) {
  if (!v.is_number()) return ctx.Error(path, std::string("expected a number, got ") + v.type_name());
  *out = v.get<double>();
  if (!std::isfinite(*out)) return ctx.Error(path, "is not a finite number");
  return Status::Ok();
}

Status PositiveNumber(const Json& v, const std::string& path, const Context& ctx,
                      double* out) {
  BEAMCAL_RETURN_IF_ERROR(Number(v, path, ctx, out));
  if (!(*out > 0.0)) return ctx.Error(path, FormatNumber(*out) + " is not positive");
  return Status::Ok();
}

Status NonNegativeNumber(const Json& v, const std::string& path, const Context& ctx,
                         double* out) {
  BEAMCAL_RETURN_IF_ERROR(Number(v, path, ctx, out));
  if (*out < 0.0) return ctx.Error(path, FormatNumber(*out) + " is negative");
  return Status::Ok();
}

Status String(const Json& v, const std::string& path, const Context& ctx, std::string* out) {
  BEAMCAL_RETURN_IF_ERROR(ExpectType(v, Json::value_t::string, "a string", path, ctx));
  *out = v.get<std::string>();
  return Status::Ok();
}

// An array of exactly n numbers.
Status Numbers(const Json& v, size_t n, const std::string& path, const Context& ctx,
               double* out) {
  if (!v.is_array())
    return ctx.Error(path, "expected an array of " + std::to_string(n) + " numbers, got " +
                               v.type_name());
  if (v.size() != n)
    return ctx.Error(path, "expected " + std::to_string(n) + " numbers, got " +
                               std::to_string(v.size()));
  for (size_t i = 0; i < n; ++i) BEAMCAL_RETURN_IF_ERROR(Number(v[i], Index(path, i), ctx, &out[i]));
  return Status::Ok();
}

Status Vector3(const Json& v, const std::string& path, const Context& ctx, Eigen::Vector3d* out) {
  return Numbers(v, 3, path, ctx, out->data());
}

Status ReadPose(const Json& v, const std::string& path, const Context& ctx, Pose* pose) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  const Json* p;
  const Json* q;
  const Json* rpy;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "p", true, path, ctx, &p));
  BEAMCAL_RETURN_IF_ERROR(Vector3(*p, Join(path, "p"), ctx, &pose->translation));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "q_wxyz", false, path, ctx, &q));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "rpy_deg", false, path, ctx, &rpy));
  if (q && rpy) return ctx.Error(path, "has both q_wxyz and rpy_deg; give exactly one");
  if (!q && !rpy) return ctx.Error(path, "needs a rotation: q_wxyz or rpy_deg");
  if (q) {
    double w[4];
    BEAMCAL_RETURN_IF_ERROR(Numbers(*q, 4, Join(path, "q_wxyz"), ctx, w));
    const double norm = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3]);
    if (std::abs(norm - 1.0) > kQuaternionNormTolerance)
      return ctx.Error(Join(path, "q_wxyz"), "norm " + FormatNorm(norm) + " is not 1");
    pose->rotation = Eigen::Quaterniond(w[0], w[1], w[2], w[3]);
  } else {
    Eigen::Vector3d a;
    BEAMCAL_RETURN_IF_ERROR(Vector3(*rpy, Join(path, "rpy_deg"), ctx, &a));
    pose->rotation = Eigen::Quaterniond(RotationFromRpyDeg(a));
  }
  return Status::Ok();
}

Status ReadAxes(const Json& v, const std::string& path, const Travel& travel,
                const Context& ctx, SensorAxes* axes) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  const struct {
    const char* key;
    double* value;
    const AxisRange* range;
  } fields[] = {{"x", &axes->x, &travel.x},
                {"y", &axes->y, &travel.y},
                {"z", &axes->z, &travel.z},
                {"theta_deg", &axes->theta_deg, &travel.theta_deg}};
  for (const auto& f : fields) {
    const Json* m;
    BEAMCAL_RETURN_IF_ERROR(Member(v, f.key, true, path, ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(Number(*m, Join(path, f.key), ctx, f.value));
    if (!f.range->Contains(*f.value))
      return ctx.Error(Join(path, f.key), FormatNumber(*f.value) + " is outside the travel [" +
                                              FormatNumber(f.range->min) + ", " +
                                              FormatNumber(f.range->max) + "]");
  }
  return Status::Ok();
}

Status ReadSensor(const Json& v, const Context& ctx, SensorSpec* sensor) {
  const std::string path = "sensor";
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "beams_deg", true, path, ctx, &m));
  const std::string beams_path = Join(path, "beams_deg");
  if (!m->is_array() || m->empty() || m->size() > 8)
    return ctx.Error(beams_path, "expected an array of 1 to 8 beam directions");
  sensor->beams_deg.assign(m->size(), 0.0);
  for (size_t i = 0; i < m->size(); ++i)
    BEAMCAL_RETURN_IF_ERROR(Number((*m)[i], Index(beams_path, i), ctx, &sensor->beams_deg[i]));

  BEAMCAL_RETURN_IF_ERROR(Member(v, "beam_width", false, path, ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(NonNegativeNumber(*m, Join(path, "beam_width"), ctx, &sensor->beam_width));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sensing_diameter", false, path, ctx, &m));
  if (m)
    BEAMCAL_RETURN_IF_ERROR(
        PositiveNumber(*m, Join(path, "sensing_diameter"), ctx, &sensor->sensing_diameter));

  BEAMCAL_RETURN_IF_ERROR(Member(v, "travel", false, path, ctx, &m));
  if (m) {
    const std::string travel_path = Join(path, "travel");
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, travel_path, ctx));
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
    BEAMCAL_RETURN_IF_ERROR(PositiveNumber(*m, Join(path, "sigma_tcp"), ctx, &s));
    sensor->sigma_tcp = s;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sigma_tcp_xyz", false, path, ctx, &m));
  if (m) {
    Eigen::Vector3d s;
    const std::string p = Join(path, "sigma_tcp_xyz");
    BEAMCAL_RETURN_IF_ERROR(Vector3(*m, p, ctx, &s));
    for (int i = 0; i < 3; ++i)
      if (!(s[i] > 0.0)) return ctx.Error(Index(p, i), FormatNumber(s[i]) + " is not positive");
    sensor->sigma_tcp_xyz = s;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sigma_edge", false, path, ctx, &m));
  if (m) {
    double s;
    BEAMCAL_RETURN_IF_ERROR(PositiveNumber(*m, Join(path, "sigma_edge"), ctx, &s));
    sensor->sigma_edge = s;
  }
  return Status::Ok();
}

Status ReadTools(const Json& v, const Context& ctx, std::vector<Tool>* tools) {
  const std::string path = "tools";
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  if (v.empty()) return ctx.Error(path, "no tools: name at least one");
  for (const auto& [name, spec] : v.items()) {
    const std::string tool_path = Join(path, name);
    if (name.empty()) return ctx.Error(path, "a tool has an empty name");
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(spec, tool_path, ctx));
    Tool tool;
    tool.name = name;
    const Json* m;
    BEAMCAL_RETURN_IF_ERROR(Member(spec, "radius", false, tool_path, ctx, &m));
    if (m) BEAMCAL_RETURN_IF_ERROR(NonNegativeNumber(*m, Join(tool_path, "radius"), ctx, &tool.radius));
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
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sensor_height", false, path, ctx, &m));
  if (m) {
    const std::string p = Join(path, "sensor_height");
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, p, ctx));
    HeightPrior prior;
    const Json* f;
    BEAMCAL_RETURN_IF_ERROR(Member(*m, "value", true, p, ctx, &f));
    BEAMCAL_RETURN_IF_ERROR(Number(*f, Join(p, "value"), ctx, &prior.value));
    BEAMCAL_RETURN_IF_ERROR(Member(*m, "sigma", true, p, ctx, &f));
    BEAMCAL_RETURN_IF_ERROR(PositiveNumber(*f, Join(p, "sigma"), ctx, &prior.sigma));
    priors->sensor_height = prior;
  }
  return Status::Ok();
}

Status ReadEdge(const Json& v, const std::string& path, const SensorSpec& sensor,
                const Context& ctx, Edge* edge) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "beam", true, path, ctx, &m));
  const std::string beam_path = Join(path, "beam");
  if (!m->is_number_integer())
    return ctx.Error(beam_path, std::string("expected a beam index, got ") + m->type_name());
  const auto beam = m->get<std::int64_t>();
  if (beam < 0 || beam >= static_cast<std::int64_t>(sensor.beams_deg.size()))
    return ctx.Error(beam_path, "beam " + std::to_string(beam) + " does not exist (the sensor has " +
                                    std::to_string(sensor.beams_deg.size()) + " beams)");
  edge->beam = static_cast<int>(beam);
  BEAMCAL_RETURN_IF_ERROR(Member(v, "blocked", true, path, ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ExpectType(*m, Json::value_t::boolean, "true or false",
                                     Join(path, "blocked"), ctx));
  edge->blocked = m->get<bool>();
  BEAMCAL_RETURN_IF_ERROR(Member(v, "axes", true, path, ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ReadAxes(*m, Join(path, "axes"), sensor.travel, ctx, &edge->axes));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "scan", false, path, ctx, &m));
  if (m) {
    std::string scan;
    BEAMCAL_RETURN_IF_ERROR(String(*m, Join(path, "scan"), ctx, &scan));
    if (scan == "x") edge->scan = ScanAxis::kX;
    else if (scan == "y") edge->scan = ScanAxis::kY;
    else if (scan == "z") edge->scan = ScanAxis::kZ;
    else if (scan == "theta") edge->scan = ScanAxis::kTheta;
    else return ctx.Error(Join(path, "scan"), "\"" + scan + "\" is not one of x, y, z, theta");
  }
  return Status::Ok();
}

Status ReadObservation(const Json& v, const Session& session, Context* ctx,
                       Observation* obs) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, "", *ctx));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "id", true, "", *ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(String(*m, "id", *ctx, &obs->id));
  if (obs->id.empty()) return ctx->Error("id", "is empty");
  ctx->scope += " (id " + Json(obs->id).dump() + ")";

  BEAMCAL_RETURN_IF_ERROR(Member(v, "tool", false, "", *ctx, &m));
  if (m) {
    BEAMCAL_RETURN_IF_ERROR(String(*m, "tool", *ctx, &obs->tool));
    if (!session.FindTool(obs->tool))
      return ctx->Error("tool", "unknown tool \"" + obs->tool + "\" (not under \"tools\")");
  } else if (session.tools.size() == 1) {
    obs->tool = session.tools[0].name;
  } else {
    return ctx->Error("tool", "missing (the session has " + std::to_string(session.tools.size()) +
                                  " tools)");
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "stage", false, "", *ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(String(*m, "stage", *ctx, &obs->stage));

  BEAMCAL_RETURN_IF_ERROR(Member(v, "flange", true, "", *ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ReadPose(*m, "flange", *ctx, &obs->base_from_flange));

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
  if (!obs->tcp_in_sensor && obs->edges.empty())
    return ctx->Error("", "has neither tcp_S nor edges: nothing was measured");
  return Status::Ok();
}

Status ReadTruth(const Json& v, const Context& ctx, Session* session) {
  const std::string path = "truth";
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  Truth truth;
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "sensor", true, path, ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ReadPose(*m, Join(path, "sensor"), ctx, &truth.base_from_sensor));
  BEAMCAL_RETURN_IF_ERROR(Member(v, "tools", false, path, ctx, &m));
  if (m) {
    const std::string tools_path = Join(path, "tools");
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, tools_path, ctx));
    for (const auto& [name, value] : m->items()) {
      if (!session->FindTool(name))
        return ctx.Error(Join(tools_path, name), "unknown tool (not under \"tools\")");
      Eigen::Vector3d t;
      BEAMCAL_RETURN_IF_ERROR(Vector3(value, Join(tools_path, name), ctx, &t));
      truth.tcp_in_flange.emplace_back(name, t);
    }
  }
  session->truth = truth;
  return Status::Ok();
}

// Turns nlohmann's byte offset into "line:column" for parse errors.
std::string LineColumn(const std::string& text, size_t byte) {
  size_t line = 1, column = 1;
  for (size_t i = 0; i < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  return std::to_string(line) + ":" + std::to_string(column);
}

// nlohmann's what() reads "[json.exception.parse_error.101] parse error at
// line 1, column 2: syntax error ..." or "[json.exception.out_of_range.406]
// number overflow parsing '1e999'"; keep the part a user needs.
std::string ParseErrorText(const std::string& what) {
  std::string text = what;
  if (!text.empty() && text[0] == '[') {
    const size_t end = text.find("] ");
    if (end != std::string::npos) text = text.substr(end + 2);
  }
  if (text.rfind("parse error", 0) == 0) {
    const size_t colon = text.find(": ");
    if (colon != std::string::npos) text = text.substr(colon + 2);
  }
  // Control bytes from the input must not reach the terminal.
  for (char& c : text)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) c = '?';
  return text;
}

struct TooDeep {};

StatusOr<Json> ParseJson(const std::string& text, const std::string& name,
                         const ReadOptions& options) {
  if (text.empty()) return Status::InvalidInput(name + ": the file is empty");
  const int max_depth = options.max_depth;
  const Json::parser_callback_t check_depth = [max_depth](int depth, Json::parse_event_t,
                                                          Json&) {
    if (depth > max_depth) throw TooDeep();
    return true;
  };
  try {
    return Json::parse(text, check_depth);
  } catch (const TooDeep&) {
    return Status::InvalidInput(name + ": JSON nested deeper than " +
                                std::to_string(max_depth) + " levels");
  } catch (const Json::parse_error& e) {
    return Status::InvalidInput(name + ":" + LineColumn(text, e.byte == 0 ? 0 : e.byte - 1) +
                                ": malformed JSON: " + ParseErrorText(e.what()));
  } catch (const Json::out_of_range& e) {
    // A number too large for a double: nlohmann names the literal but not
    // where it is; find it.
    const std::string what = e.what();
    std::string where;
    const size_t open = what.find('\''), close = what.rfind('\'');
    if (open != std::string::npos && close > open) {
      const size_t at = text.find(what.substr(open + 1, close - open - 1));
      if (at != std::string::npos) where = ":" + LineColumn(text, at);
    }
    return Status::InvalidInput(name + where + ": malformed JSON: " + ParseErrorText(what));
  } catch (const Json::exception& e) {
    return Status::InvalidInput(name + ": malformed JSON: " + ParseErrorText(e.what()));
  }
}

Status CheckHeader(const Json& doc, const char* format, const Context& ctx) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(doc, "", ctx));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "format", true, "", ctx, &m));
  std::string f;
  BEAMCAL_RETURN_IF_ERROR(String(*m, "format", ctx, &f));
  if (f != format) return ctx.Error("format", "\"" + f + "\" is not \"" + format + "\"");
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "version", true, "", ctx, &m));
  if (!m->is_number_integer() || m->get<std::int64_t>() != 1)
    return ctx.Error("version", m->dump() + " is not supported (only version 1)");
  return Status::Ok();
}

// ---------------------------------------------------------------------------
// Writing.

Json Vec(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

Json PoseJson(const Pose& pose) {
  const Eigen::Quaterniond& q = pose.rotation;
  return Json{{"p", Vec(pose.translation)}, {"q_wxyz", Json::array({q.w(), q.x(), q.y(), q.z()})}};
}

Json AxesJson(const SensorAxes& a) {
  return Json{{"x", a.x}, {"y", a.y}, {"z", a.z}, {"theta_deg", a.theta_deg}};
}

Json Optional(const std::optional<double>& v) { return v ? Json(*v) : Json(nullptr); }

// Refuses NaN and infinity anywhere (nlohmann would silently write null).
Status CheckFinite(const Json& v, const std::string& path) {
  if (v.is_number_float() && !std::isfinite(v.get<double>()))
    return Status::InvalidInput("refusing to write a non-finite number at " +
                                (path.empty() ? std::string("the top") : path));
  if (v.is_object()) {
    for (const auto& [k, child] : v.items()) BEAMCAL_RETURN_IF_ERROR(CheckFinite(child, Join(path, k)));
  } else if (v.is_array()) {
    for (size_t i = 0; i < v.size(); ++i) BEAMCAL_RETURN_IF_ERROR(CheckFinite(v[i], Index(path, i)));
  }
  return Status::Ok();
}

StatusOr<std::string> Dump(const Json& doc) {
  BEAMCAL_RETURN_IF_ERROR(CheckFinite(doc, ""));
  return doc.dump(1) + "\n";
}

}  // namespace

const char* ScanAxisName(ScanAxis axis) {
  switch (axis) {
    case ScanAxis::kX: return "x";
    case ScanAxis::kY: return "y";
    case ScanAxis::kZ: return "z";
    case ScanAxis::kTheta: return "theta";
    case ScanAxis::kUnknown: break;
  }
  return "";
}

StatusOr<Session> ParseSession(const std::string& text, const std::string& name,
                               const ReadOptions& options) {
  StatusOr<Json> parsed = ParseJson(text, name, options);
  if (!parsed.ok()) return parsed.status();
  const Json& doc = *parsed;
  Context ctx{name, ""};
  BEAMCAL_RETURN_IF_ERROR(CheckHeader(doc, "beamcal-session", ctx));

  Session session;
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "sensor", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ReadSensor(*m, ctx, &session.sensor));
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "tools", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ReadTools(*m, ctx, &session.tools));
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "priors", false, "", ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(ReadPriors(*m, ctx, &session.priors));

  BEAMCAL_RETURN_IF_ERROR(Member(doc, "observations", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ExpectType(*m, Json::value_t::array, "an array", "observations", ctx));
  session.observations.resize(m->size());
  std::map<std::string, size_t> index_of_id;
  for (size_t i = 0; i < m->size(); ++i) {
    Context obs_ctx{name, Index("observations", i)};
    Observation& obs = session.observations[i];
    BEAMCAL_RETURN_IF_ERROR(ReadObservation((*m)[i], session, &obs_ctx, &obs));
    const auto [it, inserted] = index_of_id.emplace(obs.id, i);
    if (!inserted)
      return obs_ctx.Error("id", "duplicate of observations[" + std::to_string(it->second) + "]");
  }

  BEAMCAL_RETURN_IF_ERROR(Member(doc, "truth", false, "", ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(ReadTruth(*m, ctx, &session));
  return session;
}

StatusOr<std::string> ReadFileToString(const std::string& path, std::uintmax_t max_bytes) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) return Status::InvalidInput(path + ": no such file");
  if (!std::filesystem::is_regular_file(status))
    return Status::InvalidInput(path + ": not a regular file");
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) return Status::InvalidInput(path + ": cannot read its size: " + ec.message());
  if (size > max_bytes)
    return Status::InvalidInput(path + ": " + std::to_string(size) + " bytes is larger than the " +
                                std::to_string(max_bytes) + "-byte limit");
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::InvalidInput(path + ": cannot open");
  std::string text(size, '\0');
  in.read(text.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size)
    return Status::InvalidInput(path + ": read failed");
  return text;
}

StatusOr<Session> ReadSessionFile(const std::string& path, const ReadOptions& options) {
  StatusOr<std::string> text = ReadFileToString(path, options.max_file_bytes);
  if (!text.ok()) return text.status();
  return ParseSession(*text, path, options);
}

StatusOr<std::string> SessionToJson(const Session& session) {
  const SensorSpec& s = session.sensor;
  Json sensor{{"beams_deg", s.beams_deg},
              {"beam_width", s.beam_width},
              {"sensing_diameter", s.sensing_diameter}};
  auto range = [](const AxisRange& r) { return Json::array({r.min, r.max}); };
  sensor["travel"] = Json{{"x", range(s.travel.x)},
                          {"y", range(s.travel.y)},
                          {"z", range(s.travel.z)},
                          {"theta_deg", range(s.travel.theta_deg)}};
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
  Json observations = Json::array();
  for (const Observation& o : session.observations) {
    Json obs{{"id", o.id}, {"tool", o.tool}};
    if (!o.stage.empty()) obs["stage"] = o.stage;
    obs["flange"] = PoseJson(o.base_from_flange);
    if (o.axes) obs["axes"] = AxesJson(*o.axes);
    if (o.tcp_in_sensor) obs["tcp_S"] = Vec(*o.tcp_in_sensor);
    if (!o.edges.empty()) {
      Json edges = Json::array();
      for (const Edge& e : o.edges) {
        Json edge{{"beam", e.beam}, {"blocked", e.blocked}, {"axes", AxesJson(e.axes)}};
        if (e.scan != ScanAxis::kUnknown) edge["scan"] = ScanAxisName(e.scan);
        edges.push_back(edge);
      }
      obs["edges"] = edges;
    }
    observations.push_back(obs);
  }
  doc["observations"] = observations;
  if (session.truth) {
    Json truth_tools = Json::object();
    for (const auto& [name, t] : session.truth->tcp_in_flange) truth_tools[name] = Vec(t);
    doc["truth"] = Json{{"sensor", PoseJson(session.truth->base_from_sensor)},
                        {"tools", truth_tools}};
  }
  return Dump(doc);
}

Status WriteSessionFile(const Session& session, const std::string& path) {
  StatusOr<std::string> text = SessionToJson(session);
  if (!text.ok()) return text.status().WithPrefix(path);
  return WriteFileAtomically(path, *text);
}

Status WriteFileAtomically(const std::string& path, const std::string& content) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path tmp = target.parent_path() /
                       ("." + target.filename().string() + ".tmp" + std::to_string(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return Status::Failed(path + ": cannot create " + tmp.string());
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) {
      out.close();
      std::error_code ignored;
      fs::remove(tmp, ignored);
      return Status::Failed(path + ": write failed");
    }
  }
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    return Status::Failed(path + ": cannot rename the temporary file: " + ec.message());
  }
  return Status::Ok();
}

// ---------------------------------------------------------------------------
// Result files.

StatusOr<std::string> ResultToJson(const CalibrationResult& r) {
  const Eigen::Quaterniond& q = r.base_from_sensor.rotation;
  const Eigen::Matrix3d rotation = q.toRotationMatrix();
  Json sensor{{"p", Vec(r.base_from_sensor.translation)},
              {"q_wxyz", Json::array({q.w(), q.x(), q.y(), q.z()})},
              {"rpy_deg", Vec(RpyDegFromRotation(rotation))},
              {"zxz_deg", Vec(ZxzDegFromRotation(rotation))}};
  Json p_sigma = Json::array(), rot_sigma = Json::array();
  for (int i = 0; i < 3; ++i) {
    p_sigma.push_back(Optional(r.sensor_p_sigma[i]));
    rot_sigma.push_back(Optional(r.sensor_rot_sigma_deg[i]));
  }
  Json tools = Json::object();
  for (const ToolResult& t : r.tools) {
    Json sigma = Json::array();
    for (int i = 0; i < 3; ++i) sigma.push_back(Optional(t.sigma[i]));
    Json tool{{"offset", Vec(t.offset)}, {"sigma", sigma}};
    if (t.reference) tool["reference"] = true;
    if (t.radius) {
      tool["radius"] = *t.radius;
      tool["radius_sigma"] = Optional(t.radius_sigma);
    }
    tools[t.name] = tool;
  }
  Json matrix = Json::array();
  for (Eigen::Index i = 0; i < r.covariance.rows(); ++i) {
    Json row = Json::array();
    for (Eigen::Index j = 0; j < r.covariance.cols(); ++j) {
      const bool known = static_cast<size_t>(i) < r.determined.size() &&
                         static_cast<size_t>(j) < r.determined.size() && r.determined[i] &&
                         r.determined[j];
      row.push_back(known ? Json(r.covariance(i, j)) : Json(nullptr));
    }
    matrix.push_back(row);
  }
  Json doc{{"format", "beamcal-result"},
           {"version", 1},
           {"method", r.method},
           {"sensor", sensor},
           {"sensor_sigma", {{"p", p_sigma}, {"rot_deg", rot_sigma}}},
           {"tools", tools},
           {"covariance", {{"order", r.covariance_labels}, {"matrix", matrix}}},
           {"residuals",
            {{"count", r.residuals.count},
             {"rms", r.residuals.rms},
             {"max", r.residuals.max},
             {"outliers", r.residuals.outliers}}},
           {"observability", {{"rank", r.rank}, {"unobservable", r.unobservable}}},
           {"solver",
            {{"iterations", r.iterations}, {"termination", r.termination}, {"time_ms", r.time_ms}}}};
  if (!r.notes.empty()) {
    Json notes = Json::object();
    for (const auto& [k, v] : r.notes) notes[k] = v;
    doc["notes"] = notes;
  }
  if (r.truth_error) {
    Json tools_error = Json::object();
    for (const auto& [name, d] : r.truth_error->tool_offset_mm)
      tools_error[name] = Json{{"offset_mm", Vec(d)}, {"norm_mm", d.norm()}};
    doc["truth_error"] = Json{{"tools", tools_error},
                              {"sensor_p_mm", r.truth_error->sensor_p_mm},
                              {"sensor_rot_deg", r.truth_error->sensor_rot_deg}};
  }
  return Dump(doc);
}

Status WriteResultFile(const CalibrationResult& result, const std::string& path) {
  StatusOr<std::string> text = ResultToJson(result);
  if (!text.ok()) return text.status().WithPrefix(path);
  return WriteFileAtomically(path, *text);
}

namespace {

Status OptionalNumbers(const Json& v, const std::string& path, const Context& ctx,
                       std::optional<double>* out) {
  if (!v.is_array() || v.size() != 3) return ctx.Error(path, "expected 3 numbers or nulls");
  for (size_t i = 0; i < 3; ++i) {
    if (v[i].is_null()) {
      out[i].reset();
      continue;
    }
    double x;
    BEAMCAL_RETURN_IF_ERROR(Number(v[i], Index(path, i), ctx, &x));
    out[i] = x;
  }
  return Status::Ok();
}

}  // namespace

StatusOr<CalibrationResult> ParseResult(const std::string& text, const std::string& name,
                                        const ReadOptions& options) {
  StatusOr<Json> parsed = ParseJson(text, name, options);
  if (!parsed.ok()) return parsed.status();
  const Json& doc = *parsed;
  Context ctx{name, ""};
  BEAMCAL_RETURN_IF_ERROR(CheckHeader(doc, "beamcal-result", ctx));
  CalibrationResult r;
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "method", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(String(*m, "method", ctx, &r.method));
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "sensor", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "sensor", ctx));
  {
    // The pose is read from p and q_wxyz; rpy_deg and zxz_deg are derived.
    Json pose{{"p", m->value("p", Json())}, {"q_wxyz", m->value("q_wxyz", Json())}};
    BEAMCAL_RETURN_IF_ERROR(ReadPose(pose, "sensor", ctx, &r.base_from_sensor));
  }
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "sensor_sigma", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "sensor_sigma", ctx));
  const Json* f;
  BEAMCAL_RETURN_IF_ERROR(Member(*m, "p", true, "sensor_sigma", ctx, &f));
  BEAMCAL_RETURN_IF_ERROR(OptionalNumbers(*f, "sensor_sigma.p", ctx, r.sensor_p_sigma));
  BEAMCAL_RETURN_IF_ERROR(Member(*m, "rot_deg", true, "sensor_sigma", ctx, &f));
  BEAMCAL_RETURN_IF_ERROR(OptionalNumbers(*f, "sensor_sigma.rot_deg", ctx, r.sensor_rot_sigma_deg));

  BEAMCAL_RETURN_IF_ERROR(Member(doc, "tools", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "tools", ctx));
  for (const auto& [tool_name, spec] : m->items()) {
    const std::string path = Join("tools", tool_name);
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(spec, path, ctx));
    ToolResult t;
    t.name = tool_name;
    BEAMCAL_RETURN_IF_ERROR(Member(spec, "offset", true, path, ctx, &f));
    BEAMCAL_RETURN_IF_ERROR(Vector3(*f, Join(path, "offset"), ctx, &t.offset));
    BEAMCAL_RETURN_IF_ERROR(Member(spec, "sigma", true, path, ctx, &f));
    BEAMCAL_RETURN_IF_ERROR(OptionalNumbers(*f, Join(path, "sigma"), ctx, t.sigma));
    t.reference = spec.value("reference", false);
    BEAMCAL_RETURN_IF_ERROR(Member(spec, "radius", false, path, ctx, &f));
    if (f) {
      double radius;
      BEAMCAL_RETURN_IF_ERROR(Number(*f, Join(path, "radius"), ctx, &radius));
      t.radius = radius;
    }
    r.tools.push_back(t);
  }

  BEAMCAL_RETURN_IF_ERROR(Member(doc, "covariance", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "covariance", ctx));
  BEAMCAL_RETURN_IF_ERROR(Member(*m, "order", true, "covariance", ctx, &f));
  if (!f->is_array()) return ctx.Error("covariance.order", "expected an array of names");
  for (size_t i = 0; i < f->size(); ++i) {
    std::string label;
    BEAMCAL_RETURN_IF_ERROR(String((*f)[i], Index("covariance.order", i), ctx, &label));
    r.covariance_labels.push_back(label);
  }
  const size_t n = r.covariance_labels.size();
  BEAMCAL_RETURN_IF_ERROR(Member(*m, "matrix", true, "covariance", ctx, &f));
  if (!f->is_array() || f->size() != n)
    return ctx.Error("covariance.matrix", "expected " + std::to_string(n) + " rows");
  r.covariance = Eigen::MatrixXd::Zero(n, n);
  r.determined.assign(n, true);
  for (size_t i = 0; i < n; ++i) {
    const Json& row = (*f)[i];
    const std::string row_path = Index("covariance.matrix", i);
    if (!row.is_array() || row.size() != n)
      return ctx.Error(row_path, "expected " + std::to_string(n) + " entries");
    r.determined[i] = !row[i].is_null();
    for (size_t j = 0; j < n; ++j) {
      if (row[j].is_null()) continue;
      BEAMCAL_RETURN_IF_ERROR(Number(row[j], Index(row_path, j), ctx, &r.covariance(i, j)));
    }
  }

  BEAMCAL_RETURN_IF_ERROR(Member(doc, "residuals", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "residuals", ctx));
  r.residuals.count = m->value("count", 0);
  r.residuals.rms = m->value("rms", 0.0);
  r.residuals.max = m->value("max", 0.0);
  r.residuals.outliers = m->value("outliers", std::vector<std::string>());
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "observability", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "observability", ctx));
  r.rank = m->value("rank", 0);
  r.unobservable = m->value("unobservable", std::vector<std::string>());
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "solver", true, "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "solver", ctx));
  r.iterations = m->value("iterations", 0);
  r.termination = m->value("termination", std::string());
  r.time_ms = m->value("time_ms", 0.0);
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "notes", false, "", ctx, &m));
  if (m && m->is_object())
    for (const auto& [k, v] : m->items())
      if (v.is_string()) r.notes.emplace_back(k, v.get<std::string>());
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "truth_error", false, "", ctx, &m));
  if (m) {
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "truth_error", ctx));
    TruthError e;
    const Json* tools_error;
    BEAMCAL_RETURN_IF_ERROR(Member(*m, "tools", true, "truth_error", ctx, &tools_error));
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(*tools_error, "truth_error.tools", ctx));
    for (const auto& [tool_name, spec] : tools_error->items()) {
      const std::string path = Join("truth_error.tools", tool_name);
      BEAMCAL_RETURN_IF_ERROR(ExpectObject(spec, path, ctx));
      BEAMCAL_RETURN_IF_ERROR(Member(spec, "offset_mm", true, path, ctx, &f));
      Eigen::Vector3d d;
      BEAMCAL_RETURN_IF_ERROR(Vector3(*f, Join(path, "offset_mm"), ctx, &d));
      e.tool_offset_mm.emplace_back(tool_name, d);
    }
    BEAMCAL_RETURN_IF_ERROR(Member(*m, "sensor_p_mm", true, "truth_error", ctx, &f));
    BEAMCAL_RETURN_IF_ERROR(Number(*f, "truth_error.sensor_p_mm", ctx, &e.sensor_p_mm));
    BEAMCAL_RETURN_IF_ERROR(Member(*m, "sensor_rot_deg", true, "truth_error", ctx, &f));
    BEAMCAL_RETURN_IF_ERROR(Number(*f, "truth_error.sensor_rot_deg", ctx, &e.sensor_rot_deg));
    r.truth_error = e;
  }
  return r;
}

StatusOr<CalibrationResult> ReadResultFile(const std::string& path, const ReadOptions& options) {
  StatusOr<std::string> text = ReadFileToString(path, options.max_file_bytes);
  if (!text.ok()) return text.status();
  return ParseResult(*text, path, options);
}

}  // namespace beamcal
