#include "estimator/check_report.h"

#include "core/json_document.h"
#include "core/json_reader.h"
#include "core/json_writer.h"
#include "core/utc.h"

namespace beamcal {

using json::Json;

StatusOr<std::string> CheckReportToJson(const ToolCheckReport& r, const CheckReportSource& source) {
  Json doc;
  doc["format"] = "beamcal-check";
  doc["version"] = 1;
  doc["calibration"] = {{"file", source.calibration_file}, {"sha256", source.calibration_sha256}};
  doc["session"] = {{"file", source.session_file}, {"sha256", source.session_sha256}};
  doc["created_utc"] = source.created_utc;
  Json tools = Json::object();
  for (const ToolShiftResult& t : r.tools) {
    tools[t.name] = {{"offset_before", json::Vec(t.offset_before)},
                     {"offset_now", json::Vec(t.offset_now)},
                     {"shift_mm", json::Vec(t.shift_mm)},
                     {"shift_sigma_mm", json::Vec(t.ShiftSigma())},
                     {"shift_norm_mm", t.shift_mm.norm()},
                     {"chi2", t.chi2},
                     {"dof", t.dof},
                     {"p_value", t.p_value},
                     {"verdict", t.verdict}};
  }
  doc["tools"] = tools;
  const SensorShiftResult& s = r.sensor;
  auto optional_vec = [](const std::optional<Eigen::Vector3d>& v) {
    return v ? json::Vec(*v) : Json(nullptr);
  };
  doc["sensor"] = {{"shift_p_mm", optional_vec(s.shift_p_mm)},
                   {"shift_rot_deg", optional_vec(s.shift_rot_deg)},
                   {"chi2", s.tested ? Json(s.chi2) : Json(nullptr)},
                   {"dof", s.dof},
                   {"p_value", s.tested ? Json(s.p_value) : Json(nullptr)},
                   {"verdict", s.verdict}};
  doc["tolerance_mm"] = r.tolerance_mm;
  doc["alpha"] = r.alpha;
  doc["sigma_tcp_mm"] = r.sigma_tcp_mm;
  doc["verdict"] = r.verdict;
  doc["advice"] = r.advice;
  if (!r.warnings.empty()) doc["warnings"] = r.warnings;
  return json::DumpFinite(doc);
}

namespace {

using json::Context;
using json::Required;

// One of `allowed`, as the writer puts it.
Status Verdict(const Json& obj, const std::string& path, const Context& ctx,
               std::initializer_list<const char*> allowed, std::string* out) {
  BEAMCAL_RETURN_IF_ERROR(Required(obj, "verdict", path, ctx, json::String, out));
  std::string list;
  for (const char* a : allowed) {
    if (*out == a) return Status::Ok();
    list += (list.empty() ? "" : ", ") + std::string(a);
  }
  return ctx.Error(json::Join(path, "verdict"), "\"" + *out + "\" is not one of " + list);
}

Status Sigmas(const Json& v, const std::string& path, const Context& ctx, Eigen::Vector3d* out) {
  return json::Numbers(v, 3, path, ctx, out->data(), json::NonNegativeNumber);
}

Status ReadTool(const Json& t, const std::string& path, const Context& ctx,
                CheckReportEntry::ToolEntry* tool) {
  BEAMCAL_RETURN_IF_ERROR(json::ExpectObject(t, path, ctx));
  BEAMCAL_RETURN_IF_ERROR(Required(t, "offset_now", path, ctx, json::Vector3, &tool->offset_now));
  BEAMCAL_RETURN_IF_ERROR(Required(t, "shift_sigma_mm", path, ctx, Sigmas, &tool->shift_sigma_mm));
  return Verdict(t, path, ctx, {"unchanged", "changed", "out-of-tolerance"}, &tool->verdict);
}

}  // namespace

// As strict as the session and result readers (core/json_reader.h): every
// field history uses is required, finite and in range, named by its path.
StatusOr<CheckReportEntry> ParseCheckReport(const std::string& text, const std::string& name) {
  StatusOr<Json> parsed = json::ParseJson(text, name, ReadOptions());
  if (!parsed.ok()) return parsed.status();
  const Json& doc = *parsed;
  const Context ctx(name);
  BEAMCAL_RETURN_IF_ERROR(json::CheckHeader(doc, "beamcal-check", ctx));
  CheckReportEntry e;
  BEAMCAL_RETURN_IF_ERROR(Required(doc, "created_utc", "", ctx, json::String, &e.created_utc));
  StatusOr<double> created = ParseUtc(e.created_utc, name + ": created_utc");
  if (!created.ok()) return created.status();
  e.created_s = *created;
  BEAMCAL_RETURN_IF_ERROR(
      Verdict(doc, "", ctx, {"ok", "out-of-tolerance", "sensor-moved"}, &e.verdict));
  BEAMCAL_RETURN_IF_ERROR(
      Required(doc, "tolerance_mm", "", ctx, json::PositiveNumber, &e.tolerance_mm));
  const Json* tools;
  BEAMCAL_RETURN_IF_ERROR(json::Member(doc, "tools", true, "", ctx, &tools));
  BEAMCAL_RETURN_IF_ERROR(json::ExpectObject(*tools, "tools", ctx));
  for (const auto& [tool, t] : tools->items()) {
    CheckReportEntry::ToolEntry entry;
    entry.name = tool;
    BEAMCAL_RETURN_IF_ERROR(ReadTool(t, json::Join("tools", tool), ctx, &entry));
    e.tools.push_back(entry);
  }
  return e;
}

}  // namespace beamcal
