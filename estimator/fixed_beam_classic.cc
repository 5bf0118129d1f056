#include "estimator/fixed_beam_classic.h"

#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <string>

#include "core/geometry.h"
#include "core/text.h"

namespace beamcal {
namespace {

// Sign patterns of the beams' directions within these of the best are the
// same fit (a fork symmetric under a half turn): rotation misfit (sum of
// squared unit-vector differences) and line misfit (mm^2).
constexpr double kRotationTie = 1e-4;
constexpr double kLineTieMm2 = 1e-2;
// Sides of the shank (cosines) within this are the same side.
constexpr double kSideTie = 1e-3;

int ToolIndex(const Session& session, const Observation& o) {
  const Tool* tool = session.FindTool(o.tool);
  return tool ? static_cast<int>(tool - session.tools.data()) : -1;
}

// The latched flange position corrected by the known latency.
Eigen::Vector3d CorrectedPosition(const Edge& e, double latency_ms) {
  const Eigen::Vector3d v = e.flange_velocity.value_or(Eigen::Vector3d::Zero());
  return e.base_from_flange->translation - v * (latency_ms * 1e-3);
}

// The smallest right singular vector of the rows of `rows` (unit normals),
// and whether they span a plane (their middle singular value).
struct NullDirection {
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
  bool determined = false;
};
NullDirection NullOf(const std::vector<Eigen::Vector3d>& rows, double min_spread) {
  NullDirection out;
  if (rows.size() < 2) return out;
  Eigen::MatrixXd m(rows.size(), 3);
  for (size_t i = 0; i < rows.size(); ++i) m.row(i) = rows[i].transpose();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m, Eigen::ComputeFullV);
  out.direction = svd.matrixV().col(2);
  out.determined = svd.singularValues()(1) >= min_spread;
  return out;
}

struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0.0;  // normal . x = offset.
};

// The crossings of one tool at one flange orientation: per beam the centres,
// and the plane they lie in (the flange translations at which the tool's
// axis, R t / |t| from the flange origin, meets the beam line:
// A + span(d, R t)).
struct OrientationGroup {
  int tool = 0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  std::vector<std::vector<BeamCrossing>> crossings;   // By beam.
  std::vector<std::vector<Eigen::Vector3d>> centres;  // By beam, two-way pairs merged.
  std::vector<std::optional<Plane>> planes;           // By beam.
  std::optional<Eigen::Vector3d> axis;                // R t / |t| up to sign, in {B}.
};

std::vector<OrientationGroup> GroupCrossings(const std::vector<BeamCrossing>& crossings,
                                             int num_beams,
                                             const FixedBeamClassicOptions& options) {
  std::vector<OrientationGroup> groups;
  for (const BeamCrossing& c : crossings) {
    OrientationGroup* group = nullptr;
    for (OrientationGroup& g : groups)
      if (g.tool == c.tool &&
          RotationErrorDeg(g.rotation, c.flange_rotation) <= options.orientation_group_deg)
        group = &g;
    if (!group) {
      groups.push_back(OrientationGroup{c.tool, c.flange_rotation, {}, {}, {}, std::nullopt});
      group = &groups.back();
      group->crossings.resize(num_beams);
      group->planes.resize(num_beams);
    }
    group->crossings[c.beam].push_back(c);
  }
  return groups;
}

// The two-way pairs of the crossings of one beam at one orientation:
// opposite paths, centres apart along the path only. partner[i] is i's
// partner, i itself for a crossing without one.
std::vector<size_t> TwoWayPartners(const std::vector<BeamCrossing>& crossings,
                                   const FixedBeamClassicOptions& options) {
  std::vector<size_t> partner(crossings.size());
  std::iota(partner.begin(), partner.end(), size_t{0});
  std::vector<bool> used(crossings.size(), false);
  for (size_t i = 0; i < crossings.size(); ++i) {
    if (used[i]) continue;
    const BeamCrossing& a = crossings[i];
    for (size_t j = i + 1; j < crossings.size() && partner[i] == i; ++j) {
      const BeamCrossing& b = crossings[j];
      if (used[j] || !(a.path.dot(b.path) < -0.99)) continue;
      const Eigen::Vector3d apart = b.centre - a.centre;
      const double along = apart.dot(a.path);
      if (std::abs(along) <= options.two_way_along_mm &&
          (apart - along * a.path).norm() <= options.two_way_across_mm)
        partner[i] = j;
    }
    used[i] = used[partner[i]] = true;
    partner[partner[i]] = i;
  }
  return partner;
}

// The centres of one beam at one orientation, each two-way pair averaged
// into one: a latency moves the two centres apart along the path,
// symmetrically, and a plane through both would tilt.
std::vector<Eigen::Vector3d> TwoWayCentres(const std::vector<BeamCrossing>& crossings,
                                           const FixedBeamClassicOptions& options) {
  std::vector<Eigen::Vector3d> centres;
  const std::vector<size_t> partner = TwoWayPartners(crossings, options);
  for (size_t i = 0; i < crossings.size(); ++i)
    if (partner[i] >= i)
      centres.push_back(0.5 * (crossings[i].centre + crossings[partner[i]].centre));
  return centres;
}

// Each group's plane per beam (3 or more centres not on one line), then its
// tool axis: normal to the planes of two or more beams.
void FitPlanesAndAxes(const FixedBeamClassicOptions& options,
                      std::vector<OrientationGroup>* groups) {
  for (OrientationGroup& g : *groups) {
    std::vector<Eigen::Vector3d> normals;
    g.centres.resize(g.crossings.size());
    for (size_t k = 0; k < g.crossings.size(); ++k) {
      g.centres[k] = TwoWayCentres(g.crossings[k], options);
      const std::vector<Eigen::Vector3d>& points = g.centres[k];
      if (points.size() < 3) continue;
      const Eigen::Vector3d mean =
          std::accumulate(points.begin(), points.end(), Eigen::Vector3d(Eigen::Vector3d::Zero())) /
          static_cast<double>(points.size());
      Eigen::MatrixXd m(points.size(), 3);
      for (size_t i = 0; i < points.size(); ++i) m.row(i) = (points[i] - mean).transpose();
      Eigen::JacobiSVD<Eigen::MatrixXd> svd(m, Eigen::ComputeFullV);
      if (svd.singularValues()(1) / std::sqrt(static_cast<double>(points.size())) <
          options.min_centre_spread_mm)
        continue;
      const Eigen::Vector3d normal = svd.matrixV().col(2);
      g.planes[k] = Plane{normal, normal.dot(mean)};
      normals.push_back(normal);
    }
    const NullDirection axis = NullOf(normals, options.min_normal_spread);
    if (axis.determined) g.axis = axis.direction;
  }
}

// Beam k's line in {B}: its direction lies in every plane of it (normal to
// their normals, which must span a plane: two or more orientations of the
// tool's axis), its points satisfy every plane's equation (the point closest
// to the base's origin).
std::vector<std::optional<BeamLine>> BeamLinesInBase(const std::vector<OrientationGroup>& groups,
                                                     int num_beams,
                                                     const FixedBeamClassicOptions& options) {
  std::vector<std::optional<BeamLine>> lines(num_beams);
  for (int k = 0; k < num_beams; ++k) {
    std::vector<Eigen::Vector3d> normals;
    std::vector<double> offsets;
    for (const OrientationGroup& g : groups)
      if (g.planes[k]) {
        normals.push_back(g.planes[k]->normal);
        offsets.push_back(g.planes[k]->offset);
      }
    const NullDirection direction = NullOf(normals, options.min_normal_spread);
    if (!direction.determined) continue;
    Eigen::MatrixXd n(normals.size() + 1, 3);
    Eigen::VectorXd c(normals.size() + 1);
    for (size_t i = 0; i < normals.size(); ++i) {
      n.row(i) = normals[i].transpose();
      c(i) = offsets[i];
    }
    n.row(normals.size()) = direction.direction.transpose();  // The point nearest the origin.
    c(normals.size()) = 0.0;
    BeamLine line;
    line.direction = direction.direction;
    line.point = n.jacobiSvd(Eigen::ComputeThinU | Eigen::ComputeThinV).solve(c);
    lines[k] = line;
  }
  return lines;
}

// Tool k's axis direction in {F} from its groups' axes (signs made to
// agree with the first), up to sign.
std::optional<Eigen::Vector3d> ToolAxisInFlange(const std::vector<OrientationGroup>& groups,
                                                int tool) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  std::optional<Eigen::Vector3d> first;
  for (const OrientationGroup& g : groups) {
    if (g.tool != tool || !g.axis) continue;
    Eigen::Vector3d in_flange = g.rotation.transpose() * *g.axis;
    if (!first) first = in_flange;
    if (in_flange.dot(*first) < 0.0) in_flange = -in_flange;
    sum += in_flange;
  }
  if (!first) return std::nullopt;
  return sum.normalized();
}

// The tool's length along its axis from its tip edges: the ball of radius
// `reach` at flange + L R a touches the beam line, |P (p - A) + L P R a| =
// reach (P = I - d d^T), with the beam beyond the TCP from the flange: of
// the two roots the one of smaller |L| (the vertex where they merge under
// noise). The median over the tip edges.
std::optional<double> ToolLength(const std::vector<UnpairedEdge>& unpaired, int tool,
                                 const Eigen::Vector3d& axis_in_flange, double reach,
                                 const std::vector<std::optional<BeamLine>>& lines,
                                 const FixedBeamClassicOptions& options, int* tip_edges) {
  std::vector<double> lengths;
  const double min_cos = std::cos(options.max_tip_path_angle_deg * kDegToRad);
  for (const UnpairedEdge& e : unpaired) {
    if (e.tool != tool || !lines[e.beam]) continue;
    const Eigen::Vector3d axis = e.base_from_flange.rotation * axis_in_flange;
    if (e.velocity.norm() > 0.0 && std::abs(e.velocity.normalized().dot(axis)) < min_cos) continue;
    const BeamLine& line = *lines[e.beam];
    const Eigen::Matrix3d across =
        Eigen::Matrix3d::Identity() - line.direction * line.direction.transpose();
    const Eigen::Vector3d w0 = across * (e.base_from_flange.translation - line.point);
    const Eigen::Vector3d w1 = across * axis;
    const double a = w1.squaredNorm();
    if (a < 1e-6) continue;  // The axis along the beam: no tip there.
    const double vertex = -w0.dot(w1) / a;
    const double discriminant = vertex * vertex - (w0.squaredNorm() - reach * reach) / a;
    const double half = std::sqrt(std::max(0.0, discriminant));
    const double low = vertex - half, high = vertex + half;
    lengths.push_back(std::abs(low) < std::abs(high) ? low : high);
  }
  *tip_edges = static_cast<int>(lengths.size());
  if (lengths.empty()) return std::nullopt;
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
  return lengths[lengths.size() / 2];
}

// H_S^B from the beam lines in {B} and in {S} (sensor.beams): the rotation
// by Kabsch on the directions, for every choice of their signs (a line has
// none), the position by least squares on the lines' offsets. Sign choices
// that fit alike are sensors half-turned about an axis that maps every beam
// line onto itself (two beams: their common normal; a planar fork through
// one point: its normal, and for a right angle each beam too), which no
// measurement of lines can tell apart. A convention decides: +z of {S} on
// the tool's side (the shank, TCP to flange, along it), then +x of {S}
// along +x of {B}.
struct SensorFit {
  Pose base_from_sensor;
  bool by_convention = false;
};

// One choice of the directions' signs (bit i flips beam i's): the sensor
// pose and how well it maps the lines of {S} onto those of {B}.
struct SensorCandidate {
  Pose pose;
  double rotation_misfit = 0.0, line_misfit = 0.0;
};
SensorCandidate FitSensor(const SensorSpec& sensor, const std::vector<int>& beams,
                          const std::vector<std::optional<BeamLine>>& lines, int signs) {
  const int n = static_cast<int>(beams.size());
  std::vector<Eigen::Vector3d> y(n);
  std::vector<Eigen::Matrix3d> across(n);
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n; ++i) {
    y[i] = ((signs >> i) & 1 ? -1.0 : 1.0) * lines[beams[i]]->direction;
    across[i] = Eigen::Matrix3d::Identity() - y[i] * y[i].transpose();
    h += y[i] * sensor.Beam(beams[i]).direction.transpose();
  }
  const Eigen::Matrix3d r = ProjectToRotation(h);
  Eigen::Matrix3d sum_across = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    sum_across += across[i];
    rhs += across[i] * (lines[beams[i]]->point - r * sensor.Beam(beams[i]).point);
  }
  SensorCandidate c;
  const Eigen::Vector3d p = sum_across.ldlt().solve(rhs);
  for (int i = 0; i < n; ++i) {
    const BeamLine s = sensor.Beam(beams[i]);
    c.rotation_misfit += (r * s.direction - y[i]).squaredNorm();
    c.line_misfit += (across[i] * (r * s.point + p - lines[beams[i]]->point)).squaredNorm();
  }
  c.pose = Pose(r, p);
  return c;
}

SensorFit SensorFromLines(const SensorSpec& sensor, const std::vector<int>& beams,
                          const std::vector<std::optional<BeamLine>>& lines,
                          const Eigen::Vector3d& shank_in_base) {
  using Candidate = SensorCandidate;
  std::vector<Candidate> candidates;
  for (int signs = 0; signs < (1 << beams.size()); ++signs)
    candidates.push_back(FitSensor(sensor, beams, lines, signs));
  double best_rotation = candidates.front().rotation_misfit;
  for (const Candidate& c : candidates) best_rotation = std::min(best_rotation, c.rotation_misfit);
  std::vector<Candidate> tied;
  for (const Candidate& c : candidates)
    if (c.rotation_misfit <= best_rotation + kRotationTie) tied.push_back(c);
  double best_line = tied.front().line_misfit;
  for (const Candidate& c : tied) best_line = std::min(best_line, c.line_misfit);
  // Of the fits alike, z of {S} on the shank's side first, then x of {S}
  // along x of {B}.
  const Eigen::Vector3d shank = shank_in_base.normalized();
  std::vector<Candidate> alike;
  double best_side = -2.0;
  for (const Candidate& c : tied) {
    if (c.line_misfit > best_line + kLineTieMm2) continue;
    alike.push_back(c);
    best_side = std::max(best_side, (c.pose.rotation.conjugate() * shank).z());
  }
  SensorFit fit;
  double best_x = -2.0;
  int ties = 0;
  for (const Candidate& c : alike) {
    if ((c.pose.rotation.conjugate() * shank).z() < best_side - kSideTie) continue;
    ++ties;
    const double x = (c.pose.rotation * Eigen::Vector3d::UnitX()).x();
    if (x > best_x) {
      best_x = x;
      fit.base_from_sensor = c.pose;
    }
  }
  fit.by_convention = ties > 1;
  return fit;
}

std::string BeamList(const std::vector<int>& beams) {
  std::string s;
  for (int k : beams) s += (s.empty() ? "" : ", ") + std::to_string(k);
  return s;
}

// The beams whose lines the crossings placed; Unobservable unless two of
// them are not parallel (the sensor frame needs them).
StatusOr<std::vector<int>> PlacedBeams(const SensorSpec& sensor,
                                       const std::vector<std::optional<BeamLine>>& lines,
                                       const FixedBeamClassicOptions& options) {
  std::vector<int> determined, missing;
  for (int k = 0; k < sensor.NumBeams(); ++k) (lines[k] ? determined : missing).push_back(k);
  for (size_t i = 0; i < determined.size(); ++i)
    for (size_t j = i + 1; j < determined.size(); ++j)
      if (sensor.Beam(determined[i]).direction.cross(sensor.Beam(determined[j]).direction).norm() >
          options.min_normal_spread)
        return determined;
  return Status::Unobservable(
      "classic: the crossings determine the line of " +
      (determined.empty() ? std::string("no beam") : "beam(s) " + BeamList(determined)) +
      ", and the sensor frame needs two beams that are not parallel; a beam's line needs "
      "crossings (entry and exit in one pass) at 3 or more places not on one line in each of "
      "two or more flange orientations whose tool axes differ" +
      (missing.empty() ? std::string() : " (missing for beam(s) " + BeamList(missing) + ")"));
}

// Tool k's offset: the given one for a reference tool, else its axis times
// its length; `tip_edges` the edges that gave the length.
StatusOr<ToolResult> ClassicTool(const Session& session, int k,
                                 const std::vector<OrientationGroup>& groups,
                                 const std::vector<UnpairedEdge>& unpaired,
                                 const std::vector<std::optional<BeamLine>>& lines,
                                 const FixedBeamClassicOptions& options, int* tip_edges) {
  const Tool& tool = session.tools[k];
  ToolResult t;
  t.name = tool.name;
  t.reference = tool.offset.has_value();
  if (tool.offset) {
    t.offset = *tool.offset;
    return t;
  }
  const std::optional<Eigen::Vector3d> axis = ToolAxisInFlange(groups, k);
  if (!axis)
    return Status::Unobservable(
        "classic: tool " + tool.name +
        ": no flange orientation whose crossings place two beams that are not parallel (3 or "
        "more crossing centres not on one line per beam): its axis is undetermined");
  const std::optional<double> length = ToolLength(
      unpaired, k, *axis, tool.radius + 0.5 * session.sensor.beam_width, lines, options, tip_edges);
  if (!length)
    return Status::Unobservable(
        "classic: tool " + tool.name +
        ": no tip edge (a beam clearing or blocked as the tool moves along its axis, in a pass "
        "that starts or ends with that beam blocked): its length along the axis is "
        "undetermined; add the search along the tool axis until the beams clear");
  t.offset = *length * *axis;
  return t;
}

}  // namespace

FixedBeamEdges PairLatchedEdges(const Session& session, const FixedBeamClassicOptions& options) {
  FixedBeamEdges out;
  const double latency_ms = session.sensor.latency_ms.value_or(0.0);
  for (const Observation& o : session.observations) {
    const int tool = ToolIndex(session, o);
    if (tool < 0) continue;
    for (int k = 0; k < session.sensor.NumBeams(); ++k) {
      std::vector<const Edge*> edges;
      for (const Edge& e : o.edges)
        if (e.beam == k && e.base_from_flange) edges.push_back(&e);
      if (edges.empty()) continue;
      // Along the path: the first velocity's direction (file order without).
      const Edge* moving = nullptr;
      for (const Edge* e : edges)
        if (!moving && e->flange_velocity && !e->flange_velocity->isZero()) moving = e;
      if (moving) {
        const Eigen::Vector3d along = moving->flange_velocity->normalized();
        std::stable_sort(edges.begin(), edges.end(), [&](const Edge* a, const Edge* b) {
          return CorrectedPosition(*a, latency_ms).dot(along) <
                 CorrectedPosition(*b, latency_ms).dot(along);
        });
      }
      auto unpaired = [&](const Edge* e) {
        out.unpaired.push_back(UnpairedEdge{
            tool, k, Pose(e->base_from_flange->rotation, CorrectedPosition(*e, latency_ms)),
            e->flange_velocity.value_or(Eigen::Vector3d::Zero())});
      };
      const Edge* entry = nullptr;
      for (const Edge* e : edges) {
        if (e->blocked) {
          if (entry) unpaired(entry);
          entry = e;
          continue;
        }
        if (entry && RotationErrorDeg(entry->base_from_flange->rotation,
                                      e->base_from_flange->rotation) <= options.max_pass_turn_deg) {
          const Eigen::Vector3d velocity = entry->flange_velocity.value_or(Eigen::Vector3d::Zero());
          out.crossings.push_back(BeamCrossing{
              tool, k, entry->base_from_flange->rotation.toRotationMatrix(),
              0.5 * (CorrectedPosition(*entry, latency_ms) + CorrectedPosition(*e, latency_ms)),
              velocity.isZero() ? Eigen::Vector3d(Eigen::Vector3d::Zero())
                                : Eigen::Vector3d(velocity.normalized()),
              velocity.norm()});
        } else {
          if (entry) unpaired(entry);
          unpaired(e);
        }
        entry = nullptr;
      }
      if (entry) unpaired(entry);
    }
  }
  return out;
}

std::optional<double> TwoWayLatencyMs(const Session& session,
                                      const FixedBeamClassicOptions& options) {
  if (!options.Check().ok()) return std::nullopt;
  std::vector<double> latencies_ms;
  for (const OrientationGroup& g : GroupCrossings(PairLatchedEdges(session, options).crossings,
                                                  session.sensor.NumBeams(), options))
    for (const std::vector<BeamCrossing>& crossings : g.crossings) {
      const std::vector<size_t> partner = TwoWayPartners(crossings, options);
      for (size_t i = 0; i < crossings.size(); ++i) {
        const BeamCrossing& a = crossings[i];
        const BeamCrossing& b = crossings[partner[i]];
        if (partner[i] <= i || !(a.speed_mm_s > 0.0 && b.speed_mm_s > 0.0)) continue;
        // a.centre = c + |v_a| tau a.path, b.centre = c - |v_b| tau a.path.
        const double along = (a.centre - b.centre).dot(a.path);
        latencies_ms.push_back(1e3 * along / (a.speed_mm_s + b.speed_mm_s));
      }
    }
  if (latencies_ms.empty()) return std::nullopt;
  auto middle = latencies_ms.begin() + latencies_ms.size() / 2;
  std::nth_element(latencies_ms.begin(), middle, latencies_ms.end());
  return *middle;
}

StatusOr<CalibrationResult> EstimateFixedBeamClassic(const Session& session,
                                                     const FixedBeamClassicOptions& options) {
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  const int num_beams = session.sensor.NumBeams();
  const FixedBeamEdges edges = PairLatchedEdges(session, options);
  if (edges.crossings.empty())
    return Status::Unobservable(
        "classic: no crossing (a beam blocked and cleared in one pass of latched edges): the "
        "classic method of fixed-beam units needs passes through the beams");
  std::vector<OrientationGroup> groups = GroupCrossings(edges.crossings, num_beams, options);
  FitPlanesAndAxes(options, &groups);
  const std::vector<std::optional<BeamLine>> lines = BeamLinesInBase(groups, num_beams, options);

  StatusOr<std::vector<int>> placed = PlacedBeams(session.sensor, lines, options);
  if (!placed.ok()) return placed.status();
  const std::vector<int>& determined = *placed;

  CalibrationResult result;
  result.method = "classic";
  result.termination = "CLOSED_FORM";
  Eigen::Vector3d shank_in_base = Eigen::Vector3d::Zero();
  int tip_edges_total = 0;
  for (size_t k = 0; k < session.tools.size(); ++k) {
    int tip_edges = 0;
    StatusOr<ToolResult> t = ClassicTool(session, static_cast<int>(k), groups, edges.unpaired,
                                         lines, options, &tip_edges);
    if (!t.ok()) return t.status();
    tip_edges_total += tip_edges;
    // The shank's direction (TCP to flange) in {B}, over the tool's orientations.
    if (t->offset.norm() > 0.0)
      for (const OrientationGroup& g : groups)
        if (g.tool == static_cast<int>(k)) shank_in_base -= (g.rotation * t->offset).normalized();
    result.tools.push_back(*t);
  }

  const SensorFit sensor = SensorFromLines(session.sensor, determined, lines, shank_in_base);
  result.base_from_sensor = sensor.base_from_sensor;
  result.notes.emplace_back("crossings", std::to_string(edges.crossings.size()) + " crossings in " +
                                             std::to_string(groups.size()) +
                                             " flange orientations, beams " + BeamList(determined) +
                                             " placed; " + std::to_string(tip_edges_total) +
                                             " tip edges");
  if (sensor.by_convention)
    result.notes.emplace_back("sensor_side",
                              "the beam lines fit a half-turned sensor alike (a symmetric fork): "
                              "+z of {S} taken on the tool's side, towards its flange, then +x "
                              "of {S} along +x of {B}");
  if (session.sensor.latency_ms)
    result.notes.emplace_back(
        "latency", "the known latency " + FormatNumber("%g", *session.sensor.latency_ms) +
                       " ms corrected; the classic method does not estimate one");
  result.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  AddTruthError(session, &result);
  return result;
}

}  // namespace beamcal
