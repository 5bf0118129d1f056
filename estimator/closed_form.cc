#include "estimator/closed_form.h"

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>

#include "core/geometry.h"
#include "core/option_check.h"
#include "core/text.h"
#include "glog/logging.h"

namespace beamcal {
namespace {

std::string Quoted(const std::string& s) { return "'" + s + "'"; }

double WrapDeg360(double a) {
  a = std::fmod(a, 360.0);
  if (a < 0.0) a += 360.0;
  return a >= 360.0 ? a - 360.0 : a;  // -1e-17 + 360 rounds to 360.
}

// The paper's v (in the xz- or yz-plane of {B}, neither horizontal nor
// vertical) and w (along x_B or y_B), among the located translations.
void FindPaperTranslations(const std::vector<const Translation*>& translations, double tol_deg,
                           const Translation** v, const Translation** w) {
  const double tol = std::sin(tol_deg * kDegToRad);
  *v = *w = nullptr;
  for (const Translation* t : translations) {
    const Eigen::Vector3d d = t->flange_move_in_base / t->flange_move_in_base.norm();
    const bool no_x = std::abs(d.x()) <= tol, no_y = std::abs(d.y()) <= tol,
               no_z = std::abs(d.z()) <= tol;
    if (!*w && no_z && (no_x != no_y)) *w = t;
    if (!*v && !no_z && (no_x != no_y)) *v = t;
  }
}

// A located observation's TCP in base orientation relative to the sensor
// origin, R_S^B m = p_F + R_F t - p_S.
Eigen::Vector3d InBase(const Eigen::Matrix3d& r, const Observation& o) {
  return r * *o.tcp_in_sensor;
}

}  // namespace

const char* HeightSourceName(HeightSource source) {
  switch (source) {
    case HeightSource::kAuto:
      return "auto";
    case HeightSource::kPrior:
      return "sensor_height prior";
    case HeightSource::kReferenceTool:
      return "reference tool";
    case HeightSource::kReorientation:
      return "reorientation";
  }
  return "";
}

Status ClosedFormOptions::Check() const {
  return OptionCheck("ClosedFormOptions")
      .Member("circle_fit", circle_fit.Check())
      .Member("motions", motions.Check())
      .Greater("min_translation_angle_deg", min_translation_angle_deg, 0.0)
      .AtMost("min_translation_angle_deg", min_translation_angle_deg, 90.0)
      .Greater("min_reorientation_tilt_deg", min_reorientation_tilt_deg, 0.0)
      .Less("min_reorientation_tilt_deg", min_reorientation_tilt_deg, 180.0);
}

std::string ClosedFormMethodName(CircleFitMethod method) {
  if (method == CircleFitMethod::kKasa) return "closed-form";
  return std::string("closed-form-") + CircleFitMethodName(method);
}

StatusOr<ClosedFormOptions> ClosedFormOptionsForMethod(const std::string& method) {
  for (CircleFitMethod m :
       {CircleFitMethod::kKasa, CircleFitMethod::kPratt, CircleFitMethod::kTaubin,
        CircleFitMethod::kHyper, CircleFitMethod::kGeometric}) {
    if (method == ClosedFormMethodName(m)) {
      ClosedFormOptions options;
      options.circle_fit.method = m;
      return options;
    }
  }
  return Status::InvalidInput("unknown closed-form method '" + method +
                              "' (closed-form, closed-form-hyper, closed-form-pratt, "
                              "closed-form-taubin, closed-form-geometric)");
}

Eigen::Vector3d PaperFormulaAnglesDeg(const Eigen::Vector3d& v_in_base,
                                      const Eigen::Vector3d& v_in_sensor,
                                      const Eigen::Vector3d& w_in_sensor) {
  // (1): the quadrant-correct arctangent, as 0 <= alpha <= 360 asks.
  const double alpha = WrapDeg360(std::atan2(v_in_sensor.y(), v_in_sensor.x()) * kRadToDeg);
  // (2): the denominators are norms (>= 0), so atan(a / b) = atan2(a, b).
  const double beta = (std::atan2(v_in_sensor.z(), std::hypot(v_in_sensor.y(), v_in_sensor.x())) -
                       std::atan2(v_in_base.z(), std::hypot(v_in_base.y(), v_in_base.x()))) *
                      kRadToDeg;
  // (6): tan^-1 of the ratio, the principal value in (-90, 90].
  double gamma = std::atan2(w_in_sensor.y(), w_in_sensor.x()) * kRadToDeg;
  if (gamma > 90.0) gamma -= 180.0;
  if (gamma <= -90.0) gamma += 180.0;
  return Eigen::Vector3d(alpha, beta, gamma);
}

// Stage 1. Within one flange orientation the TCP moves with the flange:
// m_j = R^T p_F,j + const, so the centred points of each orientation group
// satisfy p_F,j - mean(p_F) = R (m_j - mean(m)). R maximizes
// sum tr(R^T b s^T) (Wahba's problem, least squares in the measured m with
// isotropic noise): the rotation closest to B = sum (p_F - mean)(m - mean)^T,
// exact with two non-parallel translations (B has rank 2 and the determinant
// fixes the third direction).
StatusOr<RotationStage> EstimateSensorRotation(const Session& session, const MotionSummary& motions,
                                               const ClosedFormOptions& options) {
  std::vector<const Translation*> located;
  for (const ToolMotions& m : motions.tools)
    for (const Translation& t : m.translations)
      if (t.tcp_move_in_sensor) located.push_back(&t);

  RotationStage stage;
  stage.translations = static_cast<int>(located.size());
  // Largest angle between two of the lines: smallest |cos| over all pairs of
  // distinct directions. A logged session may repeat a plan thousands of
  // times; directions within 1e-6 rad of each other count once (the angle
  // changes by less than 1e-4 deg), so the pairs are few.
  std::vector<std::array<int64_t, 3>> keys;
  keys.reserve(located.size());
  for (const Translation* t : located) {
    Eigen::Vector3d d = t->flange_move_in_base.normalized();
    const int lead = d.x() != 0.0 ? 0 : (d.y() != 0.0 ? 1 : 2);
    if (d(lead) < 0.0) d = -d;  // A line's two directions are one key.
    keys.push_back(
        {std::llround(d.x() * 1e6), std::llround(d.y() * 1e6), std::llround(d.z() * 1e6)});
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  std::vector<Eigen::Vector3d> directions;
  for (const auto& k : keys) directions.push_back(Eigen::Vector3d(k[0], k[1], k[2]).normalized());
  double min_abs_cos = 1.0;
  for (size_t a = 0; a < directions.size(); ++a)
    for (size_t b = a + 1; b < directions.size(); ++b)
      min_abs_cos = std::min(min_abs_cos, std::abs(directions[a].dot(directions[b])));
  if (located.size() >= 2) stage.max_translation_angle_deg = std::acos(min_abs_cos) * kRadToDeg;
  if (located.size() < 2 || stage.max_translation_angle_deg < options.min_translation_angle_deg) {
    return Status::Unobservable(
        "sensor rotation (paper III-A, III-B): needs two pure flange "
        "translations (same flange orientation, TCP located before and "
        "after) at least " +
        FormatNumber("%.1f", options.min_translation_angle_deg) + " deg from parallel; found " +
        std::to_string(located.size()) +
        (located.size() >= 2
             ? " (largest angle " + FormatNumber("%.2f", stage.max_translation_angle_deg) + " deg)"
             : std::string()) +
        ": add a move in the yz- or xz-plane of {B} and one along x_B or y_B");
  }

  Eigen::Matrix3d b = Eigen::Matrix3d::Zero();
  for (const ToolMotions& m : motions.tools) {
    for (const std::vector<int>& group : m.orientation_groups) {
      std::vector<int> members;
      for (int i : group)
        if (session.observations[i].tcp_in_sensor) members.push_back(i);
      if (members.size() < 2) continue;
      Eigen::Vector3d mean_flange = Eigen::Vector3d::Zero(), mean_tcp = Eigen::Vector3d::Zero();
      for (int i : members) {
        mean_flange += session.observations[i].base_from_flange.translation;
        mean_tcp += *session.observations[i].tcp_in_sensor;
      }
      mean_flange /= members.size();
      mean_tcp /= members.size();
      for (int i : members)
        b += (session.observations[i].base_from_flange.translation - mean_flange) *
             (*session.observations[i].tcp_in_sensor - mean_tcp).transpose();
    }
  }
  stage.base_from_sensor_rotation = ProjectToRotation(b);
  stage.zxz_deg = ZxzDegFromRotation(stage.base_from_sensor_rotation);

  const Translation* v;
  const Translation* w;
  FindPaperTranslations(located, options.motions.same_axis_deg, &v, &w);
  if (v && w) {
    PaperFormulaAngles p;
    p.v_from = v->from;
    p.v_to = v->to;
    p.w_from = w->from;
    p.w_to = w->to;
    p.v_in_base = v->flange_move_in_base;
    p.v_in_sensor = *v->tcp_move_in_sensor;
    p.w_in_base = w->flange_move_in_base;
    p.w_in_sensor = *w->tcp_move_in_sensor;
    const Eigen::Vector3d angles = PaperFormulaAnglesDeg(p.v_in_base, p.v_in_sensor, p.w_in_sensor);
    p.alpha_deg = angles(0);
    p.beta_deg = angles(1);
    p.gamma_deg = angles(2);
    stage.paper_formulas = p;
  }
  VLOG(1) << "closed form stage 1: " << stage.translations << " translations, z-x-z "
          << stage.zxz_deg.transpose() << " deg";
  return stage;
}

// Stage 2/3. On a vertical arc R_F,j = Rz(theta_j) R_F,first and p_F is fixed,
// so u_j = R m_j = (p_F - p_S) + Rz(theta_j) t^B_first: in the xy-plane a
// circle about (p_F - p_S)_xy whose radius vector is the planar offset, and a
// constant z = (p_F - p_S)_z + t^B_z. Given the fitted centre c, the offset
// at the reference orientation is the least-squares
// t^B_ref,xy = mean_j Rz(theta_ref - theta_j) (u_j,xy - c): all points, not
// only the one at the reference. On a full circle of evenly spaced angles the
// mean of Rz(-theta_j) vanishes, so the centre's error cancels from it.
StatusOr<ArcStage> EstimateArc(const Session& session, const ToolMotions& motions, int arc_index,
                               const Eigen::Matrix3d& base_from_sensor_rotation,
                               const ClosedFormOptions& options) {
  // Callers loop over motions.arcs.
  CHECK_GE(arc_index, 0);
  CHECK_LT(arc_index, static_cast<int>(motions.arcs.size()));
  const Arc& arc = motions.arcs[arc_index];
  const std::string where = "arc at flange position " + FormatPoint(arc.flange_position);
  if (!arc.vertical)
    return Status::Unobservable(where + " is not about a vertical axis (axis " +
                                FormatPoint(arc.axis_in_base) + ")");

  ArcStage stage;
  stage.arc = arc_index;
  stage.family = arc.family;
  stage.reference_observation = *std::min_element(arc.observations.begin(), arc.observations.end());
  stage.reference_flange_rotation =
      session.observations[stage.reference_observation].base_from_flange.rotation;
  double reference_angle = 0.0;
  std::vector<double> angles;
  for (size_t k = 0; k < arc.observations.size(); ++k) {
    const int i = arc.observations[k];
    if (i == stage.reference_observation) reference_angle = arc.angles_deg[k];
    if (!session.observations[i].tcp_in_sensor) continue;
    stage.observations.push_back(i);
    angles.push_back(arc.angles_deg[k]);
  }
  int distinct = angles.empty() ? 0 : 1;
  for (size_t k = 1; k < angles.size(); ++k)
    if (angles[k] - angles[k - 1] > options.motions.same_orientation_deg) ++distinct;
  if (distinct < 3) {
    return Status::Unobservable(where + " has " + std::to_string(distinct) +
                                " located TCP(s) at distinct angles; a circle "
                                "needs at least 3: locate the TCP at >= 3 "
                                "flange orientations rotated about z_B there");
  }

  stage.span_deg = angles.back() - angles.front();
  const int n = static_cast<int>(stage.observations.size());
  Eigen::Matrix3Xd u(3, n);
  for (int k = 0; k < n; ++k)
    u.col(k) = InBase(base_from_sensor_rotation, session.observations[stage.observations[k]]);
  StatusOr<CircleFitSummary> fit = FitCircle(u.topRows<2>(), options.circle_fit);
  if (!fit.ok()) return fit.status().WithPrefix(where);
  stage.fit = *fit;

  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  for (int k = 0; k < n; ++k) {
    const Eigen::Rotation2Dd back((reference_angle - angles[k]) * kDegToRad);
    sum += back * (u.col(k).head<2>() - stage.fit.circle.center);
  }
  stage.tcp_in_base_xy = sum / n;
  stage.height_mm = u.row(2).mean() - arc.flange_position.z();
  return stage;
}

StatusOr<ToolStage> EstimateToolArcs(const Session& session, const ToolMotions& motions,
                                     const Eigen::Matrix3d& base_from_sensor_rotation,
                                     const ClosedFormOptions& options) {
  ToolStage stage;
  stage.tool = motions.tool;
  std::string skipped;
  for (size_t k = 0; k < motions.arcs.size(); ++k) {
    if (!motions.arcs[k].vertical) continue;
    StatusOr<ArcStage> arc =
        EstimateArc(session, motions, static_cast<int>(k), base_from_sensor_rotation, options);
    if (arc.ok()) {
      stage.arcs.push_back(*arc);
    } else if (arc.status().code() == StatusCode::kUnobservable) {
      skipped += "; " + arc.status().message();
    } else {
      return arc.status().WithPrefix("tool " + Quoted(motions.tool));
    }
  }
  if (stage.arcs.empty()) {
    return Status::Unobservable("tool " + Quoted(motions.tool) +
                                ": planar offset (paper III-C) needs an arc: "
                                ">= 3 located TCPs at one flange position, "
                                "the flange rotated about a vertical axis "
                                "through its origin between them; none found" +
                                skipped);
  }
  for (size_t k = 1; k < stage.arcs.size(); ++k) {
    const ArcStage& a = stage.arcs[k];
    const ArcStage& best = stage.arcs[stage.final_arc];
    if (a.span_deg > best.span_deg ||
        (a.span_deg == best.span_deg && a.observations.size() >= best.observations.size()))
      stage.final_arc = static_cast<int>(k);
  }
  const ArcStage& before = stage.arcs[stage.before_arc];
  const ArcStage& after = stage.arcs[stage.final_arc];
  stage.tcp_in_base_before.head<2>() = before.tcp_in_base_xy;
  stage.tcp_in_base_after.head<2>() = after.tcp_in_base_xy;
  return stage;
}

namespace {

Eigen::Vector3d VerticalInFlange(const ArcStage& arc) {
  return arc.reference_flange_rotation.conjugate() * Eigen::Vector3d::UnitZ();
}

double TiltDeg(const ArcStage& a, const ArcStage& b) {
  return std::acos(std::clamp(VerticalInFlange(a).dot(VerticalInFlange(b)), -1.0, 1.0)) * kRadToDeg;
}

// Reference tools: p_S = p_F + R_F t_ref - R m for each located TCP.
std::optional<HeightStage> HeightFromReferenceTools(const Session& session,
                                                    const Eigen::Matrix3d& r) {
  double sum = 0.0;
  int count = 0;
  std::vector<std::string> names;
  for (const Observation& o : session.observations) {
    const Tool* tool = session.FindTool(o.tool);
    if (!tool || !tool->offset || !o.tcp_in_sensor) continue;
    sum += (o.base_from_flange * *tool->offset - InBase(r, o)).z();
    ++count;
    if (std::find(names.begin(), names.end(), tool->name) == names.end())
      names.push_back(tool->name);
  }
  if (count == 0) return std::nullopt;
  HeightStage h;
  h.source = HeightSource::kReferenceTool;
  h.sensor_height_mm = sum / count;
  h.description = "reference tool";
  for (const std::string& n : names) h.description += " " + Quoted(n);
  h.description += " (" + std::to_string(count) + " located TCPs): p_S,z " +
                   FormatNumber("%.3f", h.sensor_height_mm) + " mm";
  return h;
}

// Two families A, B of vertical arcs of one tool (flange orientations R_A,
// R_B at their references): h_k = (R_k t)_z - p_S,z on each, and the planar
// offset b = (R_B t)_xy of the final arc B. Subtracting the heights removes
// p_S,z: [R_B row x; R_B row y; R_A row z - R_B row z] t = [b; h_A - h_B].
// Its determinant is cos(tilt) - 1 (tilt: the angle between R_A^T e_z and
// R_B^T e_z), so the tilt of the reorientation is what separates the tool's z
// from the sensor height. Then p_S,z = (R_B t)_z - h_B. A's planar offset
// (the imprecise first estimate) is not used.
struct ReorientationHeight {
  double tilt_deg = 0.0;
  double sensor_height_mm = 0.0;
  int from_observation = 0, to_observation = 0;
};

std::optional<ReorientationHeight> HeightFromReorientation(const ToolStage& tool) {
  const ArcStage& b = tool.arcs[tool.final_arc];
  const ArcStage* a = nullptr;
  double tilt = 0.0;
  for (const ArcStage& arc : tool.arcs) {
    if (arc.family == b.family) continue;
    const double t = TiltDeg(arc, b);
    if (t > tilt) {
      tilt = t;
      a = &arc;
    }
  }
  if (!a) return std::nullopt;
  const Eigen::Matrix3d ra = a->reference_flange_rotation.toRotationMatrix();
  const Eigen::Matrix3d rb = b.reference_flange_rotation.toRotationMatrix();
  Eigen::Matrix3d m;
  m.row(0) = rb.row(0);
  m.row(1) = rb.row(1);
  m.row(2) = ra.row(2) - rb.row(2);
  const Eigen::Vector3d rhs(b.tcp_in_base_xy.x(), b.tcp_in_base_xy.y(), a->height_mm - b.height_mm);
  const Eigen::Vector3d t = m.partialPivLu().solve(rhs);
  ReorientationHeight h;
  h.tilt_deg = tilt;
  h.sensor_height_mm = (rb * t).z() - b.height_mm;
  h.from_observation = a->reference_observation;
  h.to_observation = b.reference_observation;
  return h;
}

}  // namespace

StatusOr<HeightStage> EstimateSensorHeight(const Session& session,
                                           const Eigen::Matrix3d& base_from_sensor_rotation,
                                           const std::vector<ToolStage>& tools,
                                           const ClosedFormOptions& options) {
  const HeightSource wanted = options.height_source;
  const bool any = wanted == HeightSource::kAuto;
  if (any || wanted == HeightSource::kPrior) {
    if (session.priors.sensor_height) {
      HeightStage h;
      h.source = HeightSource::kPrior;
      h.sensor_height_mm = session.priors.sensor_height->value;
      h.description = "sensor_height prior " + FormatNumber("%.3f", h.sensor_height_mm) + " mm";
      return h;
    }
    if (!any)
      return Status::Unobservable(
          "height (paper III-D): the sensor_height prior was asked for but "
          "the session has no priors.sensor_height");
  }
  if (any || wanted == HeightSource::kReferenceTool) {
    if (std::optional<HeightStage> h = HeightFromReferenceTools(session, base_from_sensor_rotation))
      return *h;
    if (!any)
      return Status::Unobservable(
          "height (paper III-D): a reference tool was asked for but no tool "
          "with a known offset has a located TCP in the session");
  }
  std::string tilts;
  for (const ToolStage& tool : tools) {
    const std::optional<ReorientationHeight> r = HeightFromReorientation(tool);
    if (!r) continue;
    if (r->tilt_deg < options.min_reorientation_tilt_deg) {
      tilts += "; tool " + Quoted(tool.tool) + " is tilted only " +
               FormatNumber("%.2f", r->tilt_deg) + " deg between its arc families";
      continue;
    }
    HeightStage h;
    h.source = HeightSource::kReorientation;
    h.sensor_height_mm = r->sensor_height_mm;
    h.description = "reorientation of tool " + Quoted(tool.tool) + " between the arcs from " +
                    Quoted(session.observations[r->from_observation].id) + " and " +
                    Quoted(session.observations[r->to_observation].id) + ", tilt " +
                    FormatNumber("%.2f", r->tilt_deg) + " deg: p_S,z " +
                    FormatNumber("%.3f", h.sensor_height_mm) + " mm";
    return h;
  }
  return Status::Unobservable(
      "height (paper III-D): rotations about vertical axes cannot separate "
      "the tool's z from the sensor height; add a sensor_height prior, "
      "locate a reference tool of known offset, or reorient the tool "
      "(tilt >= " +
      FormatNumber("%.1f", options.min_reorientation_tilt_deg) +
      " deg, e.g. to hang vertical) and locate it on a second arc about z_B" + tilts);
}

StatusOr<CalibrationResult> EstimateClosedForm(const Session& session,
                                               const ClosedFormOptions& options,
                                               ClosedFormStages* stages_out) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  // The rotation stage before the rest of the analysis: a session without
  // two pure translations (general motions) stops here.
  MotionSummary motions = AnalyzeTranslations(session, options.motions);
  ClosedFormStages stages;

  StatusOr<RotationStage> rotation = EstimateSensorRotation(session, motions, options);
  if (!rotation.ok()) return rotation.status();
  stages.rotation = *rotation;
  AnalyzeRotations(session, options.motions, &motions);
  const Eigen::Matrix3d& r = stages.rotation.base_from_sensor_rotation;

  for (const Tool& tool : session.tools) {
    if (tool.offset) continue;
    const ToolMotions* m = motions.Find(tool.name);
    if (!m)
      return Status::Unobservable("tool " + Quoted(tool.name) +
                                  " has no observations: locate it on the paper's motions");
    StatusOr<ToolStage> t = EstimateToolArcs(session, *m, r, options);
    if (!t.ok()) return t.status();
    stages.tools.push_back(*t);
  }

  StatusOr<HeightStage> height = EstimateSensorHeight(session, r, stages.tools, options);
  if (!height.ok()) return height.status();
  stages.height = *height;
  const double sensor_z = stages.height.sensor_height_mm;

  CalibrationResult result;
  result.method = ClosedFormMethodName(options.circle_fit.method);
  std::vector<std::pair<std::string, Eigen::Vector3d>> offsets;
  for (ToolStage& t : stages.tools) {
    for (ArcStage& arc : t.arcs) arc.tcp_z_in_base = arc.height_mm + sensor_z;
    const ArcStage& before = t.arcs[t.before_arc];
    const ArcStage& after = t.arcs[t.final_arc];
    t.tcp_in_base_before.z() = *before.tcp_z_in_base;
    t.tcp_in_base_after.z() = *after.tcp_z_in_base;
    t.tcp_in_flange = after.reference_flange_rotation.conjugate() * t.tcp_in_base_after;
    offsets.emplace_back(t.tool, t.tcp_in_flange);
    for (const ArcStage& arc : t.arcs) result.iterations += arc.fit.iterations;
    result.notes.emplace_back(
        t.tool + ".arcs",
        t.arcs.size() == 1
            ? "one arc of " + FormatNumber("%.1f", after.span_deg) + " deg (" +
                  std::to_string(after.observations.size()) + " points): no iteration"
            : "first arc " + FormatNumber("%.1f", before.span_deg) + " deg (" +
                  std::to_string(before.observations.size()) + " points), offset from arc " +
                  FormatNumber("%.1f", after.span_deg) + " deg (" +
                  std::to_string(after.observations.size()) + " points)");
  }
  for (const Tool& tool : session.tools)
    if (tool.offset) offsets.emplace_back(tool.name, *tool.offset);
  auto offset_of = [&](const std::string& name) -> const Eigen::Vector3d* {
    for (const auto& [n, t] : offsets)
      if (n == name) return &t;
    return nullptr;
  };

  // Closed loop over every located TCP: p_S = p_F + R_F t - R m.
  Eigen::Vector3d p_sum = Eigen::Vector3d::Zero();
  int located = 0;
  for (const Observation& o : session.observations) {
    const Eigen::Vector3d* t = offset_of(o.tool);
    if (!t || !o.tcp_in_sensor) continue;
    p_sum += o.base_from_flange * *t - InBase(r, o);
    ++located;
  }
  // Stage 1 succeeded on located TCP moves of a tool with an offset by now.
  CHECK_GT(located, 0);
  stages.sensor_position = p_sum / located;
  result.base_from_sensor = Pose(r, stages.sensor_position);

  // Point residuals R^T (R_F t + p_F - p_S) - m.
  double sum_sq = 0.0;
  for (const Observation& o : session.observations) {
    const Eigen::Vector3d* t = offset_of(o.tool);
    if (!t || !o.tcp_in_sensor) continue;
    const Eigen::Vector3d e =
        r.transpose() * (o.base_from_flange * *t - stages.sensor_position) - *o.tcp_in_sensor;
    sum_sq += e.squaredNorm();
    result.residuals.max = std::max(result.residuals.max, e.cwiseAbs().maxCoeff());
  }
  result.residuals.count = 3 * located;
  result.residuals.rms = std::sqrt(sum_sq / result.residuals.count);

  for (const Tool& tool : session.tools) {
    ToolResult tr;
    tr.name = tool.name;
    tr.offset = *offset_of(tool.name);
    tr.reference = tool.offset.has_value();
    result.tools.push_back(tr);
  }
  // Each stage refuses unless its motions determine its unknowns.
  result.rank = 6 + 3 * static_cast<int>(stages.tools.size());
  result.termination = "CLOSED_FORM";
  result.notes.emplace_back("circle_fit", CircleFitMethodName(options.circle_fit.method));
  result.notes.emplace_back(
      "rotation", "Kabsch on " + std::to_string(stages.rotation.translations) +
                      " pure translations (largest angle " +
                      FormatNumber("%.1f", stages.rotation.max_translation_angle_deg) + " deg)");
  if (const auto& p = stages.rotation.paper_formulas) {
    result.notes.emplace_back(
        "paper_formulas_deg",
        "alpha " + FormatNumber("%.4f", p->alpha_deg) + ", beta " +
            FormatNumber("%.4f", p->beta_deg) + ", gamma " + FormatNumber("%.4f", p->gamma_deg) +
            " (equations 1, 2, 6 as printed; not the z-x-z angles, not used)");
  }
  result.notes.emplace_back("height_source", HeightSourceName(stages.height.source));
  result.notes.emplace_back("height_detail", stages.height.description);
  result.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  AddTruthError(session, &result);
  if (stages_out) *stages_out = std::move(stages);
  return result;
}

}  // namespace beamcal
