#include "estimator/motion_analysis.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <tuple>
#include <utility>

#include "core/geometry.h"
#include "core/option_check.h"
#include "glog/logging.h"

namespace beamcal {

Status MotionOptions::Check() const {
  return OptionCheck("MotionOptions")
      .Greater("same_orientation_deg", same_orientation_deg, 0.0)
      .Greater("same_position_mm", same_position_mm, 0.0)
      .Greater("same_axis_deg", same_axis_deg, 0.0)
      .Greater("vertical_deg", vertical_deg, 0.0);
}

namespace {

// The rotation b a^T as a rotation vector (radians): LogSO3 of its matrix,
// the values the analysis reports, or (`fast`) from the quaternion itself,
// 2 atan2(|v|, |w|) times sign(w) v / |v|, without the matrix and its
// conversion back: equal to round-off (1e-15 rad), for the arc search's
// comparisons of every pose with every other.
Eigen::Vector3d RotationBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b,
                                bool fast) {
  const Eigen::Quaterniond q = b * a.conjugate();
  if (!fast) return LogSO3(q.toRotationMatrix());
  const Eigen::AngleAxisd r(q);
  return r.angle() * r.axis();
}

}  // namespace

void RelativeRotation(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b,
                      Eigen::Vector3d* axis, double* angle_deg) {
  const Eigen::Vector3d v = RotationBetween(a, b, /*fast=*/false);
  const double angle = v.norm();
  *angle_deg = angle * kRadToDeg;
  *axis = angle > 0.0 ? Eigen::Vector3d(v / angle) : Eigen::Vector3d::UnitZ();
}

namespace {

// Groups `items` so that each joins the first group (in order of creation)
// whose first member is within the tolerance, as a scan over all groups
// would, but through a hash grid of cell size `cell` over `key(item)` (the
// neighbouring cells hold every group within reach): linear, not quadratic,
// in the number of observations. `keys(item)` gives a std::array of one or
// more points (a quaternion and its negative); `near(a, a_key, b)`, with
// a_key a's first key, is the exact test, and implies that a key of b is
// within `cell` (up to round-off) of a_key: the groups' first keys, kept with
// their cells, rule out most candidates without it.
template <int N, typename Keys, typename Near>
std::vector<std::vector<int>> GroupWithin(const std::vector<int>& items, double cell, Keys keys,
                                          Near near) {
  using Cell = std::array<long long, N>;
  using Key = Eigen::Matrix<double, N, 1>;
  auto hash = [](const Cell& c) {
    uint64_t h = 1469598103934665603ull;
    for (long long v : c) h = (h ^ static_cast<uint64_t>(v)) * 1099511628211ull;
    return h ^ (h >> 29);
  };
  // The grid as an open-addressing table (cells inline, a power of two at
  // most half full, sized when the groups outgrow it) of pairs of cells (2^N
  // pairs cover the 3^N neighbours) with each pair's groups chained through
  // `next_in_pair`, and the occupied pairs as bits (16 or more per group),
  // which skip most, empty: at 100,000 poses a node-based map of the cells
  // themselves made the grouping cost 10 us per pose in cache misses. A bit
  // never misses an occupied pair, and a group counts only with its
  // leader's cell among the 3^N neighbours: the groups are those of the scan
  // over the 3^N cells.
  struct Slot {
    Cell cell;
    int head = -1;  // Its last group; -1: an empty slot.
  };
  std::vector<Slot> slots;
  std::vector<uint64_t> occupied;
  auto bit = [&](uint64_t h) {
    const size_t b = h & (64 * occupied.size() - 1);
    return std::make_pair(b / 64, uint64_t{1} << (b % 64));
  };
  auto slot_of = [&](const Cell& c, uint64_t h) -> Slot& {
    for (size_t i = h & (slots.size() - 1);; i = (i + 1) & (slots.size() - 1))
      if (slots[i].head < 0 || slots[i].cell == c) return slots[i];
  };
  // Per item its group; per group its first member with its first key and
  // cell, and the previous group in its pair, together: one cache miss per
  // group looked at.
  struct Leader {
    Cell cell;
    Key key;
    int item;
    int next_in_pair = -1;
  };
  std::vector<int> group_of;
  std::vector<Leader> leader;
  group_of.reserve(items.size());
  leader.reserve(items.size());
  auto pair_of = [](Cell c) {
    for (long long& v : c) v = v >= 0 ? v / 2 : -((1 - v) / 2);  // floor(v / 2).
    return c;
  };
  auto insert = [&](int g) {
    const Cell p = pair_of(leader[g].cell);
    const uint64_t h = hash(p);
    Slot& slot = slot_of(p, h);
    slot.cell = p;
    leader[g].next_in_pair = slot.head;
    slot.head = g;
    const auto [word, mask] = bit(h);
    occupied[word] |= mask;
  };
  // A few items (an arc search's) are matched by a scan over the groups with
  // the same test: no table to set up.
  const bool scan = items.size() <= 32;
  // Cell indices are clamped (NaN to the low end) so that the conversion is
  // defined for any input; far-out points then share a cell, and the exact
  // test still decides.
  auto cell_of = [&](const Key& x) {
    constexpr double kLimit = 1e15;
    Cell c;
    for (int d = 0; d < N; ++d) {
      double q = std::floor(x(d) / cell);
      if (!(q > -kLimit)) q = -kLimit;
      if (!(q < kLimit)) q = kLimit;
      c[d] = static_cast<long long>(q);
    }
    return c;
  };
  // The range of the leaders' cells on each axis: a key whose neighbouring
  // cells are all outside it has no group in reach and is not looked up (most
  // negated quaternions and axes: the points of a session are on one side).
  Cell lowest, highest;
  lowest.fill(std::numeric_limits<long long>::max());
  highest.fill(std::numeric_limits<long long>::min());
  auto neighbour = [&](int g, const Cell& center) {
    bool near_cell = true;
    for (int d = 0; d < N; ++d)
      near_cell =
          near_cell && leader[g].cell[d] >= center[d] - 1 && leader[g].cell[d] <= center[d] + 1;
    return near_cell;
  };
  // Looser than `near` implies, by more than round-off.
  const double limit = cell * (1.0 + 1e-6);
  const double limit_squared = limit * limit + 1e-12;
  constexpr int kPairs = 1 << N;
  for (int item : items) {
    int found = -1;
    const auto item_keys = keys(item);
    std::array<Cell, std::tuple_size<decltype(item_keys)>::value> centers;
    for (size_t k = 0; k < centers.size(); ++k) centers[k] = cell_of(item_keys[k]);
    auto candidate = [&](int g) {
      bool close = false;
      for (const Key& x : item_keys)
        close = close || (x - leader[g].key).squaredNorm() <= limit_squared;
      return close && near(leader[g].item, leader[g].key, item);
    };
    if (scan) {
      for (int g = 0; found < 0 && g < static_cast<int>(leader.size()); ++g) {
        bool in_reach = false;
        for (const Cell& center : centers) in_reach = in_reach || neighbour(g, center);
        if (in_reach && candidate(g)) found = g;
      }
    }
    for (size_t k = 0; !scan && k < centers.size(); ++k) {
      const Cell& center = centers[k];
      bool in_reach = true;
      for (int d = 0; d < N; ++d)
        in_reach = in_reach && center[d] + 1 >= lowest[d] && center[d] - 1 <= highest[d];
      if (!in_reach) continue;
      // The pairs of cells center - 1 .. center + 1 (two per axis).
      Cell low = center, p;
      for (long long& v : low) --v;
      low = pair_of(low);
      for (int code = 0; code < kPairs; ++code) {
        for (int d = 0; d < N; ++d) p[d] = low[d] + ((code >> d) & 1);
        const uint64_t h = hash(p);
        const auto [word, mask] = bit(h);
        if (!(occupied[word] & mask)) continue;
        for (int g = slot_of(p, h).head; g >= 0; g = leader[g].next_in_pair) {
          if (found >= 0 && g > found) continue;
          if (neighbour(g, center) && candidate(g)) found = g;
        }
      }
    }
    if (found >= 0) {
      group_of.push_back(found);
      continue;
    }
    const int g = static_cast<int>(leader.size());
    group_of.push_back(g);
    leader.push_back({centers.front(), item_keys.front(), item});
    if (scan) continue;
    for (int d = 0; d < N; ++d) {
      lowest[d] = std::min(lowest[d], centers.front()[d]);
      highest[d] = std::max(highest[d], centers.front()[d]);
    }
    if (2 * leader.size() > slots.size()) {
      // The table for 1/16 of the items as groups (the axes of a large
      // session's rotations are a few groups: a table in cache), else for
      // all: one rebuild at most.
      size_t num_slots = 64;
      while (num_slots < (slots.empty() ? 2 * items.size() / 16 : 2 * items.size())) num_slots *= 2;
      slots.assign(num_slots, Slot());
      occupied.assign(8 * num_slots / 64, 0);
      for (int h = 0; h < g; ++h) insert(h);
    }
    insert(g);
  }
  // The groups, each allocated once at its size.
  std::vector<int> size(leader.size(), 0);
  for (int g : group_of) ++size[g];
  std::vector<std::vector<int>> groups(leader.size());
  for (size_t g = 0; g < groups.size(); ++g) groups[g].reserve(size[g]);
  for (size_t k = 0; k < items.size(); ++k) groups[group_of[k]].push_back(items[k]);
  return groups;
}

std::vector<std::vector<int>> GroupByPosition(const Session& session, const std::vector<int>& items,
                                              double tol_mm) {
  auto position = [&](int i) {
    return std::array<Eigen::Vector3d, 1>{session.observations[i].base_from_flange.translation};
  };
  return GroupWithin<3>(items, tol_mm, position, [&](int, const Eigen::Vector3d& a, int b) {
    return (a - session.observations[b].base_from_flange.translation).norm() <= tol_mm;
  });
}

// Rotations within tol_deg have quaternions (of either sign) within
// 2 sin(tol / 4) of each other.
std::vector<std::vector<int>> GroupByOrientation(const Session& session,
                                                 const std::vector<int>& items, double tol_deg) {
  auto quaternions = [&](int i) {
    const Eigen::Vector4d q =
        session.observations[i].base_from_flange.rotation.normalized().coeffs();
    return std::array<Eigen::Vector4d, 2>{q, -q};
  };
  const double chord = 2.0 * std::sin(0.25 * tol_deg * kDegToRad);
  return GroupWithin<4>(items, chord, quaternions, [&](int a, const Eigen::Vector4d&, int b) {
    // Quaternions further apart than the chord (by more than round-off)
    // are of rotations beyond the tolerance: no need of the exact angle.
    const Eigen::Vector4d qa =
        session.observations[a].base_from_flange.rotation.normalized().coeffs();
    const Eigen::Vector4d qb =
        session.observations[b].base_from_flange.rotation.normalized().coeffs();
    const double limit = chord * (1.0 + 1e-6);
    if (std::min((qa - qb).squaredNorm(), (qa + qb).squaredNorm()) > limit * limit) return false;
    return RotationErrorDeg(session.observations[a].base_from_flange.rotation,
                            session.observations[b].base_from_flange.rotation) <= tol_deg;
  });
}

// Arc searches try at most this many distinct orientations of one flange
// position as the arc's reference (real arcs have tens of points).
constexpr size_t kMaxArcReferences = 256;

// Axes (of either sign) within the angle whose cosine is `cos_tol`.
bool SameAxisCos(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double cos_tol) {
  return std::abs(a.dot(b)) >= cos_tol;
}

bool SameAxis(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol_deg) {
  return SameAxisCos(a, b, std::cos(tol_deg * kDegToRad));
}

// Fast rotations differ from LogSO3's by round-off, far below this (in
// degrees, and in the cosine of the angle between two axes): a comparison
// of fast values closer than this to its threshold could go the other way,
// one further away goes the same way with either.
constexpr double kCloseCall = 1e-9;

// The observations at one flange position grouped by their rotation from a
// reference: repeats of its pose, and groups sharing an axis (within
// same_axis_deg of the group's representative, the axis of its largest
// rotation, the best determined one). Kept across references: no
// allocations per reference.
struct RotationGroups {
  struct Group {
    Eigen::Vector3d axis;  // z >= 0.
    double largest_deg;
    int largest;  // Index into `members` of its largest rotation.
    int size;
    int distinct;  // Distinct orientations among it and the reference.
  };
  std::vector<int> members;                // The observations but the reference.
  std::vector<Eigen::Vector3d> rotations;  // From the reference (radians).
  std::vector<int> group;                  // Per member: -1, a repeat.
  std::vector<Group> groups;
  std::vector<int> by_group;  // Scratch: members in order of group.
  std::vector<double> angles;
};

// Groups the rotations from `reference` to the other observations of
// `cluster`, with LogSO3's rotations (`fast` false) or with the fast ones
// (RotationBetween), near ties of two angles decided by LogSO3's; then
// returns whether a decision was within kCloseCall of its threshold: if not,
// every decision (which observations repeat the reference, which share an
// axis, which member's axis stands for its group, how many are distinct) is
// the one LogSO3's rotations give.
bool GroupRotationsFrom(const Session& session, int reference, const std::vector<int>& cluster,
                        const MotionOptions& options, bool fast, RotationGroups* out) {
  const Eigen::Quaterniond& q0 = session.observations[reference].base_from_flange.rotation;
  bool close = false;
  auto compare = [&](double a, double threshold) {
    close = close || std::abs(a - threshold) <= kCloseCall;
    return a;
  };
  RotationGroups& r = *out;
  auto exact_angle = [&](int k) {
    return RotationBetween(q0, session.observations[r.members[k]].base_from_flange.rotation,
                           /*fast=*/false)
               .norm() *
           kRadToDeg;
  };
  r.members.clear();
  r.rotations.clear();
  r.group.clear();
  r.groups.clear();
  const double cos_same_axis = std::cos(options.same_axis_deg * kDegToRad);
  for (int i : cluster) {
    if (i == reference) continue;
    const int k = static_cast<int>(r.members.size());
    r.members.push_back(i);
    const Eigen::Vector3d v =
        RotationBetween(q0, session.observations[i].base_from_flange.rotation, fast);
    r.rotations.push_back(v);
    const double norm = v.norm();
    const double angle = norm * kRadToDeg;
    Eigen::Vector3d axis = norm > 0.0 ? Eigen::Vector3d(v / norm) : Eigen::Vector3d::UnitZ();
    if (compare(angle, options.same_orientation_deg) <= options.same_orientation_deg) {
      r.group.push_back(-1);
      continue;
    }
    if (axis.z() < 0.0) axis = -axis;
    int placed = -1;
    for (size_t g = 0; g < r.groups.size() && placed < 0; ++g) {
      RotationGroups::Group& group = r.groups[g];
      if (compare(std::abs(group.axis.dot(axis)), cos_same_axis) >= cos_same_axis) {  // SameAxis.
        placed = static_cast<int>(g);
        ++group.size;
        bool larger = angle > group.largest_deg;
        // A near tie (the two ends of an arc about its middle): decided as
        // LogSO3's angles decide it.
        if (fast && std::abs(angle - group.largest_deg) <= kCloseCall)
          larger = exact_angle(k) > exact_angle(group.largest);
        if (larger) {
          group.largest_deg = angle;
          group.largest = k;
          group.axis = axis;
        }
      }
    }
    if (placed < 0) {
      placed = static_cast<int>(r.groups.size());
      r.groups.push_back({axis, angle, k, 1, 0});
    }
    r.group.push_back(placed);
  }

  // Distinct orientations among each group, by signed angle about its axis:
  // the members in order of group (a counting sort), then each group's angles.
  std::vector<int>& by_group = r.by_group;
  by_group.assign(r.members.size(), 0);
  std::vector<int> start(r.groups.size() + 1, 0);
  for (int g : r.group)
    if (g >= 0) ++start[g + 1];
  for (size_t g = 0; g < r.groups.size(); ++g) start[g + 1] += start[g];
  for (size_t k = 0; k < r.members.size(); ++k)
    if (r.group[k] >= 0) by_group[start[r.group[k]]++] = static_cast<int>(k);
  int begin = 0;
  for (RotationGroups::Group& g : r.groups) {
    r.angles.assign(1, 0.0);
    for (int j = begin; j < begin + g.size; ++j)
      r.angles.push_back(r.rotations[by_group[j]].dot(g.axis) * kRadToDeg);
    begin += g.size;
    std::sort(r.angles.begin(), r.angles.end());
    g.distinct = 1;
    for (size_t k = 1; k < r.angles.size(); ++k) {
      const double step = r.angles[k] - r.angles[k - 1];
      if (compare(step, options.same_orientation_deg) > options.same_orientation_deg) ++g.distinct;
    }
  }
  return close;
}

// Arcs among the observations of one tool: cluster by flange position; within
// a cluster, repeatedly take the largest set of >= 3 distinct orientations
// rotating about one axis (so an unrelated pose at the same position, or a
// second arc about another axis there, does not hide an arc).
std::vector<Arc> FindArcs(const Session& session, const std::vector<int>& obs,
                          const MotionOptions& options) {
  const std::vector<std::vector<int>> clusters =
      GroupByPosition(session, obs, options.same_position_mm);

  std::vector<Arc> arcs;
  RotationGroups groups;
  for (const std::vector<int>& cluster : clusters) {
    // No copy of a cluster too small for an arc (most of a large session's).
    if (cluster.size() < 3) continue;
    std::vector<int> remaining = cluster;
    while (remaining.size() >= 3) {
      // The best candidate: the first reference and group with the most
      // distinct orientations. Its members: the reference's repeats, then
      // the group's, in session order.
      int best_distinct = 0, best_reference = -1, axis_member = -1;
      std::vector<int> members;
      // Repeats of one orientation give the same candidate: one reference
      // per distinct orientation.
      std::vector<int> references;
      for (const auto& g : GroupByOrientation(session, remaining, options.same_orientation_deg))
        if (references.size() < kMaxArcReferences) references.push_back(g.front());
      for (int r : references) {
        // The fast rotations decide, unless a decision was too close to
        // call with them.
        if (GroupRotationsFrom(session, r, remaining, options, /*fast=*/true, &groups))
          GroupRotationsFrom(session, r, remaining, options, /*fast=*/false, &groups);
        for (size_t g = 0; g < groups.groups.size(); ++g) {
          if (groups.groups[g].distinct <= best_distinct) continue;
          best_distinct = groups.groups[g].distinct;
          best_reference = r;
          axis_member = groups.members[groups.groups[g].largest];
          members.clear();
          for (int wanted : {-1, static_cast<int>(g)})
            for (size_t k = 0; k < groups.members.size(); ++k)
              if (groups.group[k] == wanted) members.push_back(groups.members[k]);
        }
      }
      if (best_distinct < 3) break;
      members.push_back(best_reference);

      // The arc's axis and angles from LogSO3's rotations.
      const Eigen::Quaterniond& q0 = session.observations[best_reference].base_from_flange.rotation;
      auto rotation = [&](int i) {
        return RotationBetween(q0, session.observations[i].base_from_flange.rotation,
                               /*fast=*/false);
      };
      const Eigen::Vector3d axis_rotation = rotation(axis_member);
      Eigen::Vector3d axis = axis_rotation / axis_rotation.norm();
      if (axis.z() < 0.0) axis = -axis;
      std::vector<std::pair<double, int>> by_angle;
      for (int i : members) by_angle.emplace_back(rotation(i).dot(axis) * kRadToDeg, i);
      std::sort(by_angle.begin(), by_angle.end());
      Arc arc;
      arc.axis_in_base = axis;
      arc.flange_position = session.observations[best_reference].base_from_flange.translation;
      const double first = by_angle.front().first;
      for (const auto& [angle, i] : by_angle) {
        arc.observations.push_back(i);
        arc.angles_deg.push_back(angle - first);
      }
      arc.span_deg = by_angle.back().first - first;
      arc.vertical = SameAxis(axis, Eigen::Vector3d::UnitZ(), options.vertical_deg);
      arcs.push_back(arc);

      std::vector<int> rest;
      for (int i : remaining)
        if (std::find(members.begin(), members.end(), i) == members.end()) rest.push_back(i);
      remaining = rest;
    }
  }
  auto first_observation = [](const Arc& a) {
    return *std::min_element(a.observations.begin(), a.observations.end());
  };
  std::sort(arcs.begin(), arcs.end(), [&](const Arc& a, const Arc& b) {
    return first_observation(a) < first_observation(b);
  });
  return arcs;
}

// Families of vertical arcs (same z_B seen from the flange) and the
// reorientations between consecutive families.
void FindFamilies(const Session& session, const MotionOptions& options, ToolMotions* m) {
  std::vector<Eigen::Vector3d> family_vertical;
  std::vector<int> family_first_arc;
  for (size_t k = 0; k < m->arcs.size(); ++k) {
    Arc& arc = m->arcs[k];
    if (!arc.vertical) continue;
    const int first = *std::min_element(arc.observations.begin(), arc.observations.end());
    arc.vertical_in_flange = session.observations[first].base_from_flange.rotation.conjugate() *
                             Eigen::Vector3d::UnitZ();
    for (size_t f = 0; f < family_vertical.size(); ++f) {
      if (arc.vertical_in_flange.dot(family_vertical[f]) >=
          std::cos(options.same_axis_deg * kDegToRad)) {
        arc.family = static_cast<int>(f);
        break;
      }
    }
    if (arc.family < 0) {
      arc.family = static_cast<int>(family_vertical.size());
      family_vertical.push_back(arc.vertical_in_flange);
      family_first_arc.push_back(static_cast<int>(k));
    }
  }
  m->families = static_cast<int>(family_vertical.size());
  for (size_t f = 1; f < family_first_arc.size(); ++f) {
    Reorientation r;
    r.from_arc = family_first_arc[f - 1];
    r.to_arc = family_first_arc[f];
    const Arc& a = m->arcs[r.from_arc];
    const Arc& b = m->arcs[r.to_arc];
    const int ia = *std::min_element(a.observations.begin(), a.observations.end());
    const int ib = *std::min_element(b.observations.begin(), b.observations.end());
    RelativeRotation(session.observations[ia].base_from_flange.rotation,
                     session.observations[ib].base_from_flange.rotation, &r.axis_in_base,
                     &r.angle_deg);
    r.tilt_deg = std::acos(std::clamp(a.vertical_in_flange.dot(b.vertical_in_flange), -1.0, 1.0)) *
                 kRadToDeg;
    m->reorientations.push_back(r);
  }
}

}  // namespace

MotionSummary AnalyzeMotions(const Session& session, const MotionOptions& options) {
  MotionSummary summary = AnalyzeTranslations(session, options);
  AnalyzeRotations(session, options, &summary);
  return summary;
}

MotionSummary AnalyzeTranslations(const Session& session, const MotionOptions& options) {
  BEAMCAL_CHECK_OPTIONS(options);
  MotionSummary summary;
  for (const Tool& tool : session.tools) {
    ToolMotions m;
    m.tool = tool.name;
    for (size_t i = 0; i < session.observations.size(); ++i)
      if (session.observations[i].tool == tool.name) m.observations.push_back(static_cast<int>(i));
    if (m.observations.empty()) continue;

    m.orientation_groups =
        GroupByOrientation(session, m.observations, options.same_orientation_deg);

    for (const auto& g : m.orientation_groups) {
      for (size_t k = 1; k < g.size(); ++k) {
        const Observation& a = session.observations[g[k - 1]];
        const Observation& b = session.observations[g[k]];
        const Eigen::Vector3d move =
            b.base_from_flange.translation - a.base_from_flange.translation;
        if (move.norm() <= options.same_position_mm) continue;  // A repeated locate.
        Translation t;
        t.from = g[k - 1];
        t.to = g[k];
        t.flange_move_in_base = move;
        if (a.tcp_in_sensor && b.tcp_in_sensor)
          t.tcp_move_in_sensor = *b.tcp_in_sensor - *a.tcp_in_sensor;
        m.translations.push_back(t);
      }
    }
    summary.tools.push_back(std::move(m));
  }
  return summary;
}

void AnalyzeRotations(const Session& session, const MotionOptions& options,
                      MotionSummary* summary) {
  BEAMCAL_CHECK_OPTIONS(options);
  for (ToolMotions& m : summary->tools) {
    m.arcs = FindArcs(session, m.observations, options);
    FindFamilies(session, options, &m);

    const Eigen::Quaterniond& q0 =
        session.observations[m.orientation_groups.front().front()].base_from_flange.rotation;
    // Axes of the rotations from the first orientation to each other one,
    // grouped (either sign) within same_axis_deg: unit vectors that close
    // are within 2 sin(tol / 2) of each other.
    std::vector<Eigen::Vector3d> axes(m.orientation_groups.size());
    std::vector<double> angles(m.orientation_groups.size());
    std::vector<int> rotated;
    for (size_t g = 1; g < m.orientation_groups.size(); ++g) {
      RelativeRotation(
          q0, session.observations[m.orientation_groups[g].front()].base_from_flange.rotation,
          &axes[g], &angles[g]);
      Eigen::Vector3d& axis = axes[g];
      if (axis.z() < 0.0 || (axis.z() == 0.0 && axis.x() + axis.y() < 0.0)) axis = -axis;
      rotated.push_back(static_cast<int>(g));
    }
    const double cos_same_axis = std::cos(options.same_axis_deg * kDegToRad);
    const auto axis_groups = GroupWithin<3>(
        rotated, 2.0 * std::sin(0.5 * options.same_axis_deg * kDegToRad),
        [&](int g) {
          return std::array<Eigen::Vector3d, 2>{axes[g], -axes[g]};
        },
        [&](int, const Eigen::Vector3d& a, int b) {
          return SameAxisCos(a, axes[b], cos_same_axis);
        });
    for (const auto& group : axis_groups) {
      m.rotation_axes.push_back(axes[group.front()]);
      double largest = 0.0;
      for (int g : group) largest = std::max(largest, angles[g]);
      m.rotation_angles_deg.push_back(largest);
    }
  }
}

}  // namespace beamcal
