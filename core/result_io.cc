#include "core/result_io.h"

#include <cstdint>
#include <optional>

#include "core/file_util.h"
#include "core/json_document.h"
#include "core/json_reader.h"
#include "core/json_writer.h"

namespace beamcal {
namespace {

using json::Boolean;
using json::CheckHeader;
using json::Context;
using json::ExpectObject;
using json::ExpectType;
using json::Index;
using json::Integer;
using json::Join;
using json::Json;
using json::Member;
using json::NonNegativeNumber;
using json::Number;
using json::Optional;
using json::ParseJson;
using json::ReadPose;
using json::Required;
using json::String;
using json::Strings;
using json::Vec;
using json::Vector3;

// ---------------------------------------------------------------------------
// Writing.

Json SensorJson(const Pose& base_from_sensor) {
  const Eigen::Quaterniond& q = base_from_sensor.rotation;
  const Eigen::Matrix3d rotation = q.toRotationMatrix();
  return Json{{"p", Vec(base_from_sensor.translation)},
              {"q_wxyz", Json::array({q.w(), q.x(), q.y(), q.z()})},
              {"rpy_deg", Vec(RpyDegFromRotation(rotation))},
              {"zxz_deg", Vec(ZxzDegFromRotation(rotation))}};
}

Json SigmasJson(const std::optional<double>* sigma) {
  Json out = Json::array();
  for (int i = 0; i < 3; ++i) out.push_back(Optional(sigma[i]));
  return out;
}

Json ToolsJson(const std::vector<ToolResult>& results) {
  Json tools = Json::object();
  for (const ToolResult& t : results) {
    Json tool{{"offset", Vec(t.offset)}, {"sigma", SigmasJson(t.sigma)}};
    if (t.reference) tool["reference"] = true;
    if (t.radius) {
      tool["radius"] = *t.radius;
      tool["radius_sigma"] = Optional(t.radius_sigma);
    }
    tools[t.name] = tool;
  }
  return tools;
}

// Entries of undetermined parameters are null.
Json CovarianceJson(const CalibrationResult& r) {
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
  return Json{{"order", r.covariance_labels}, {"matrix", matrix}};
}

Json ResidualsJson(const CalibrationResult& r) {
  Json residuals{{"count", r.residuals.count},
                 {"rms", r.residuals.rms},
                 {"max", r.residuals.max},
                 {"outliers", r.residuals.outliers}};
  if (r.per_observation.empty()) return residuals;
  Json per_observation = Json::array();
  for (const ObservationResidual& o : r.per_observation) {
    Json entry{{"id", o.id}};
    if (o.tcp_mm) {
      entry["tcp_mm"] = Vec(*o.tcp_mm);
      entry["norm_mm"] = o.tcp_mm->norm();
    }
    if (!o.edges_mm.empty()) entry["edges_mm"] = o.edges_mm;
    entry["whitened"] = o.whitened;
    entry["outlier"] = o.outlier;
    per_observation.push_back(entry);
  }
  residuals["per_observation"] = per_observation;
  return residuals;
}

Json ProvenanceJson(const Provenance& p) {
  return Json{{"beamcal", p.beamcal},
              {"session_file", p.session_file},
              {"session_sha256", p.session_sha256},
              {"created_utc", p.created_utc},
              {"command", p.command}};
}

Json TruthErrorJson(const TruthError& e) {
  Json tools = Json::object();
  for (const auto& [name, d] : e.tool_offset_mm)
    tools[name] = Json{{"offset_mm", Vec(d)}, {"norm_mm", d.norm()}};
  return Json{
      {"tools", tools}, {"sensor_p_mm", e.sensor_p_mm}, {"sensor_rot_deg", e.sensor_rot_deg}};
}

// ---------------------------------------------------------------------------
// Reading: every field FORMAT.md writes is required (its path named when it
// is missing), the Additions are optional, derived values (rpy_deg, norm_mm)
// are checked for type only.

// Three numbers or nulls (undetermined), each non-negative.
Status OptionalSigmas(const Json& v, const std::string& path, const Context& ctx,
                      std::optional<double>* out) {
  if (!v.is_array() || v.size() != 3)
    return ctx.Error(path, std::string("expected 3 numbers or nulls, got ") +
                               (v.is_array() ? std::to_string(v.size()) + " entries"
                                             : std::string(v.type_name())));
  for (size_t i = 0; i < 3; ++i) {
    out[i].reset();
    if (v[i].is_null()) continue;
    double x;
    BEAMCAL_RETURN_IF_ERROR(NonNegativeNumber(v[i], Index(path, i), ctx, &x));
    out[i] = x;
  }
  return Status::Ok();
}

// obj[key], required, of object type.
Status Object(const Json& obj, const char* key, const std::string& path, const Context& ctx,
              const Json** out) {
  BEAMCAL_RETURN_IF_ERROR(Member(obj, key, true, path, ctx, out));
  return ExpectObject(**out, Join(path, key), ctx);
}

Status NonNegativeInt(const Json& v, const std::string& path, const Context& ctx, int* out) {
  return Integer(v, path, ctx, 0, INT32_MAX, out);
}

Status ReadSensor(const Json& doc, const Context& ctx, CalibrationResult* r) {
  const Json* sensor;
  BEAMCAL_RETURN_IF_ERROR(Object(doc, "sensor", "", ctx, &sensor));
  const Json *p, *q;
  BEAMCAL_RETURN_IF_ERROR(Member(*sensor, "p", true, "sensor", ctx, &p));
  BEAMCAL_RETURN_IF_ERROR(Member(*sensor, "q_wxyz", true, "sensor", ctx, &q));
  BEAMCAL_RETURN_IF_ERROR(
      ReadPose(Json{{"p", *p}, {"q_wxyz", *q}}, "sensor", ctx, &r->base_from_sensor));
  for (const char* derived : {"rpy_deg", "zxz_deg"}) {
    const Json* m;
    BEAMCAL_RETURN_IF_ERROR(Member(*sensor, derived, false, "sensor", ctx, &m));
    Eigen::Vector3d unused;
    if (m) BEAMCAL_RETURN_IF_ERROR(Vector3(*m, Join("sensor", derived), ctx, &unused));
  }
  const Json* sigma;
  BEAMCAL_RETURN_IF_ERROR(Object(doc, "sensor_sigma", "", ctx, &sigma));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(*sigma, "p", true, "sensor_sigma", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(OptionalSigmas(*m, "sensor_sigma.p", ctx, r->sensor_p_sigma));
  BEAMCAL_RETURN_IF_ERROR(Member(*sigma, "rot_deg", true, "sensor_sigma", ctx, &m));
  return OptionalSigmas(*m, "sensor_sigma.rot_deg", ctx, r->sensor_rot_sigma_deg);
}

Status ReadTools(const Json& doc, const Context& ctx, CalibrationResult* r) {
  const Json* tools;
  BEAMCAL_RETURN_IF_ERROR(Object(doc, "tools", "", ctx, &tools));
  for (const auto& [name, spec] : tools->items()) {
    const std::string path = Join("tools", name);
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(spec, path, ctx));
    ToolResult t;
    t.name = name;
    BEAMCAL_RETURN_IF_ERROR(Required(spec, "offset", path, ctx, Vector3, &t.offset));
    const Json* m;
    BEAMCAL_RETURN_IF_ERROR(Member(spec, "sigma", true, path, ctx, &m));
    BEAMCAL_RETURN_IF_ERROR(OptionalSigmas(*m, Join(path, "sigma"), ctx, t.sigma));
    BEAMCAL_RETURN_IF_ERROR(Member(spec, "reference", false, path, ctx, &m));
    if (m) BEAMCAL_RETURN_IF_ERROR(Boolean(*m, Join(path, "reference"), ctx, &t.reference));
    BEAMCAL_RETURN_IF_ERROR(Member(spec, "radius", false, path, ctx, &m));
    if (m) {
      double radius;
      BEAMCAL_RETURN_IF_ERROR(NonNegativeNumber(*m, Join(path, "radius"), ctx, &radius));
      t.radius = radius;
      // Written with the radius; null when undetermined.
      const auto sigma = spec.find("radius_sigma");
      if (sigma == spec.end()) return ctx.Error(Join(path, "radius_sigma"), "missing");
      if (!sigma->is_null()) {
        double s;
        BEAMCAL_RETURN_IF_ERROR(NonNegativeNumber(*sigma, Join(path, "radius_sigma"), ctx, &s));
        t.radius_sigma = s;
      }
    }
    r->tools.push_back(t);
  }
  return Status::Ok();
}

Status ReadCovariance(const Json& doc, const Context& ctx, CalibrationResult* r) {
  const Json* covariance;
  BEAMCAL_RETURN_IF_ERROR(Object(doc, "covariance", "", ctx, &covariance));
  BEAMCAL_RETURN_IF_ERROR(
      Required(*covariance, "order", "covariance", ctx, Strings, &r->covariance_labels));
  const size_t n = r->covariance_labels.size();
  const Json* matrix;
  BEAMCAL_RETURN_IF_ERROR(Member(*covariance, "matrix", true, "covariance", ctx, &matrix));
  if (!matrix->is_array() || matrix->size() != n)
    return ctx.Error("covariance.matrix",
                     "expected " + std::to_string(n) + " rows (one per entry of order)");
  r->covariance = Eigen::MatrixXd::Zero(n, n);
  r->determined.assign(n, true);
  for (size_t i = 0; i < n; ++i) {
    const Json& row = (*matrix)[i];
    const std::string row_path = Index("covariance.matrix", i);
    if (!row.is_array() || row.size() != n)
      return ctx.Error(row_path, "expected " + std::to_string(n) + " entries");
    r->determined[i] = !row[i].is_null();
    for (size_t j = 0; j < n; ++j) {
      if (row[j].is_null()) continue;
      BEAMCAL_RETURN_IF_ERROR(Number(row[j], Index(row_path, j), ctx, &r->covariance(i, j)));
    }
  }
  return Status::Ok();
}

Status ReadObservationResidual(const Json& v, const std::string& path, const Context& ctx,
                               ObservationResidual* o) {
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(v, path, ctx));
  BEAMCAL_RETURN_IF_ERROR(Required(v, "id", path, ctx, String, &o->id));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(v, "tcp_mm", false, path, ctx, &m));
  if (m) {
    Eigen::Vector3d tcp;
    BEAMCAL_RETURN_IF_ERROR(Vector3(*m, Join(path, "tcp_mm"), ctx, &tcp));
    o->tcp_mm = tcp;
    double norm;
    BEAMCAL_RETURN_IF_ERROR(Required(v, "norm_mm", path, ctx, NonNegativeNumber, &norm));
  }
  BEAMCAL_RETURN_IF_ERROR(Member(v, "edges_mm", false, path, ctx, &m));
  if (m) {
    const std::string edges_path = Join(path, "edges_mm");
    BEAMCAL_RETURN_IF_ERROR(ExpectType(*m, Json::value_t::array, "an array", edges_path, ctx));
    o->edges_mm.resize(m->size());
    for (size_t i = 0; i < m->size(); ++i)
      BEAMCAL_RETURN_IF_ERROR(Number((*m)[i], Index(edges_path, i), ctx, &o->edges_mm[i]));
  }
  BEAMCAL_RETURN_IF_ERROR(Required(v, "whitened", path, ctx, NonNegativeNumber, &o->whitened));
  return Required(v, "outlier", path, ctx, Boolean, &o->outlier);
}

Status ReadResiduals(const Json& doc, const Context& ctx, CalibrationResult* r) {
  const Json* residuals;
  const std::string path = "residuals";
  BEAMCAL_RETURN_IF_ERROR(Object(doc, "residuals", "", ctx, &residuals));
  BEAMCAL_RETURN_IF_ERROR(
      Required(*residuals, "count", path, ctx, NonNegativeInt, &r->residuals.count));
  BEAMCAL_RETURN_IF_ERROR(
      Required(*residuals, "rms", path, ctx, NonNegativeNumber, &r->residuals.rms));
  BEAMCAL_RETURN_IF_ERROR(
      Required(*residuals, "max", path, ctx, NonNegativeNumber, &r->residuals.max));
  BEAMCAL_RETURN_IF_ERROR(
      Required(*residuals, "outliers", path, ctx, Strings, &r->residuals.outliers));
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(*residuals, "per_observation", false, path, ctx, &m));
  if (!m) return Status::Ok();
  const std::string list_path = Join(path, "per_observation");
  BEAMCAL_RETURN_IF_ERROR(ExpectType(*m, Json::value_t::array, "an array", list_path, ctx));
  r->per_observation.resize(m->size());
  for (size_t i = 0; i < m->size(); ++i)
    BEAMCAL_RETURN_IF_ERROR(
        ReadObservationResidual((*m)[i], Index(list_path, i), ctx, &r->per_observation[i]));
  return Status::Ok();
}

Status ReadSolver(const Json& doc, const Context& ctx, CalibrationResult* r) {
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Object(doc, "observability", "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(Required(*m, "rank", "observability", ctx, NonNegativeInt, &r->rank));
  BEAMCAL_RETURN_IF_ERROR(
      Required(*m, "unobservable", "observability", ctx, Strings, &r->unobservable));
  BEAMCAL_RETURN_IF_ERROR(Object(doc, "solver", "", ctx, &m));
  BEAMCAL_RETURN_IF_ERROR(
      Required(*m, "iterations", "solver", ctx, NonNegativeInt, &r->iterations));
  BEAMCAL_RETURN_IF_ERROR(Required(*m, "termination", "solver", ctx, String, &r->termination));
  return Required(*m, "time_ms", "solver", ctx, NonNegativeNumber, &r->time_ms);
}

// The optional members: notes, warnings, provenance, truth_error.
Status ReadAdditions(const Json& doc, const Context& ctx, CalibrationResult* r) {
  const Json* m;
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "notes", false, "", ctx, &m));
  if (m) {
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "notes", ctx));
    for (const auto& [key, value] : m->items()) {
      std::string note;
      BEAMCAL_RETURN_IF_ERROR(String(value, Join("notes", key), ctx, &note));
      r->notes.emplace_back(key, note);
    }
  }
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "warnings", false, "", ctx, &m));
  if (m) BEAMCAL_RETURN_IF_ERROR(Strings(*m, "warnings", ctx, &r->warnings));
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "provenance", false, "", ctx, &m));
  if (m) {
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "provenance", ctx));
    Provenance p;
    const struct {
      const char* key;
      std::string* value;
    } fields[] = {{"beamcal", &p.beamcal},
                  {"session_file", &p.session_file},
                  {"session_sha256", &p.session_sha256},
                  {"created_utc", &p.created_utc},
                  {"command", &p.command}};
    for (const auto& f : fields)
      BEAMCAL_RETURN_IF_ERROR(Required(*m, f.key, "provenance", ctx, String, f.value));
    r->provenance = p;
  }
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "sensor_latency_ms", false, "", ctx, &m));
  if (m) {
    double latency;
    BEAMCAL_RETURN_IF_ERROR(Number(*m, "sensor_latency_ms", ctx, &latency));
    r->sensor_latency_ms = latency;
    BEAMCAL_RETURN_IF_ERROR(Member(doc, "sensor_latency_sigma_ms", false, "", ctx, &m));
    if (m) {
      double sigma;
      BEAMCAL_RETURN_IF_ERROR(NonNegativeNumber(*m, "sensor_latency_sigma_ms", ctx, &sigma));
      r->sensor_latency_sigma_ms = sigma;
    }
  }
  BEAMCAL_RETURN_IF_ERROR(Member(doc, "truth_error", false, "", ctx, &m));
  if (!m) return Status::Ok();
  BEAMCAL_RETURN_IF_ERROR(ExpectObject(*m, "truth_error", ctx));
  TruthError e;
  const Json* tools;
  BEAMCAL_RETURN_IF_ERROR(Object(*m, "tools", "truth_error", ctx, &tools));
  for (const auto& [name, spec] : tools->items()) {
    const std::string path = Join("truth_error.tools", name);
    BEAMCAL_RETURN_IF_ERROR(ExpectObject(spec, path, ctx));
    Eigen::Vector3d d;
    BEAMCAL_RETURN_IF_ERROR(Required(spec, "offset_mm", path, ctx, Vector3, &d));
    e.tool_offset_mm.emplace_back(name, d);
  }
  BEAMCAL_RETURN_IF_ERROR(
      Required(*m, "sensor_p_mm", "truth_error", ctx, NonNegativeNumber, &e.sensor_p_mm));
  BEAMCAL_RETURN_IF_ERROR(
      Required(*m, "sensor_rot_deg", "truth_error", ctx, NonNegativeNumber, &e.sensor_rot_deg));
  r->truth_error = e;
  return Status::Ok();
}

}  // namespace

StatusOr<std::string> ResultToJson(const CalibrationResult& r) {
  Json doc{{"format", "beamcal-result"},
           {"version", 1},
           {"method", r.method},
           {"sensor", SensorJson(r.base_from_sensor)},
           {"sensor_sigma",
            {{"p", SigmasJson(r.sensor_p_sigma)}, {"rot_deg", SigmasJson(r.sensor_rot_sigma_deg)}}},
           {"tools", ToolsJson(r.tools)},
           {"covariance", CovarianceJson(r)},
           {"residuals", ResidualsJson(r)},
           {"observability", {{"rank", r.rank}, {"unobservable", r.unobservable}}},
           {"solver",
            {{"iterations", r.iterations}, {"termination", r.termination}, {"time_ms", r.time_ms}}},
           {"warnings", r.warnings}};
  if (r.provenance) doc["provenance"] = ProvenanceJson(*r.provenance);
  if (!r.notes.empty()) {
    Json notes = Json::object();
    for (const auto& [k, v] : r.notes) notes[k] = v;
    doc["notes"] = notes;
  }
  if (r.truth_error) doc["truth_error"] = TruthErrorJson(*r.truth_error);
  if (r.sensor_latency_ms) {
    doc["sensor_latency_ms"] = *r.sensor_latency_ms;
    doc["sensor_latency_sigma_ms"] =
        r.sensor_latency_sigma_ms ? Json(*r.sensor_latency_sigma_ms) : Json();
  }
  return json::DumpFinite(doc);
}

Status WriteResultFile(const CalibrationResult& result, const std::string& path) {
  StatusOr<std::string> text = ResultToJson(result);
  if (!text.ok()) return text.status().WithPrefix(path);
  return WriteFileAtomically(path, *text);
}

StatusOr<CalibrationResult> ParseResult(const std::string& text, const std::string& name,
                                        const ReadOptions& options) {
  StatusOr<Json> parsed = ParseJson(text, name, options);
  if (!parsed.ok()) return parsed.status();
  const Json& doc = *parsed;
  const Context ctx{name, ""};
  BEAMCAL_RETURN_IF_ERROR(CheckHeader(doc, "beamcal-result", ctx));
  CalibrationResult r;
  BEAMCAL_RETURN_IF_ERROR(Required(doc, "method", "", ctx, String, &r.method));
  BEAMCAL_RETURN_IF_ERROR(ReadSensor(doc, ctx, &r));
  BEAMCAL_RETURN_IF_ERROR(ReadTools(doc, ctx, &r));
  BEAMCAL_RETURN_IF_ERROR(ReadCovariance(doc, ctx, &r));
  BEAMCAL_RETURN_IF_ERROR(ReadResiduals(doc, ctx, &r));
  BEAMCAL_RETURN_IF_ERROR(ReadSolver(doc, ctx, &r));
  BEAMCAL_RETURN_IF_ERROR(ReadAdditions(doc, ctx, &r));
  return r;
}

StatusOr<CalibrationResult> ReadResultFile(const std::string& path, const ReadOptions& options) {
  StatusOr<std::string> text = ReadFileToString(path, options.max_file_bytes);
  if (!text.ok()) return text.status();
  return ParseResult(*text, path, options);
}

}  // namespace beamcal
