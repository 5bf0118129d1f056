#include "estimator/motion_analysis.h"

#include <algorithm>
#include <cmath>

#include "core/geometry.h"
#include "glog/logging.h"

namespace beamcal {

bool MotionOptions::Check() const {
  return same_orientation_deg > 0.0 && same_position_mm > 0.0 && same_axis_deg > 0.0 &&
         vertical_deg > 0.0;
}

void RelativeRotation(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b,
                      Eigen::Vector3d* axis, double* angle_deg) {
  const Eigen::Vector3d v = LogSO3((b * a.conjugate()).toRotationMatrix());
  const double angle = v.norm();
  *angle_deg = angle * kRadToDeg;
  *axis = angle > 0.0 ? Eigen::Vector3d(v / angle) : Eigen::Vector3d::UnitZ();
}

namespace {

bool SameAxis(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol_deg) {
  return std::abs(a.dot(b)) >= std::cos(tol_deg * kDegToRad);
}

// Arcs among the observations of one tool: cluster by flange position, then
// keep clusters of >= 3 distinct orientations about one common axis.
std::vector<Arc> FindArcs(const Session& session, const std::vector<int>& obs,
                          const MotionOptions& options) {
  std::vector<std::vector<int>> clusters;
  for (int i : obs) {
    const Eigen::Vector3d& p = session.observations[i].base_from_flange.translation;
    bool placed = false;
    for (auto& c : clusters) {
      if ((session.observations[c.front()].base_from_flange.translation - p).norm() <=
          options.same_position_mm) {
        c.push_back(i);
        placed = true;
        break;
      }
    }
    if (!placed) clusters.push_back({i});
  }

  std::vector<Arc> arcs;
  for (const auto& cluster : clusters) {
    if (cluster.size() < 3) continue;
    const Eigen::Quaterniond& q0 = session.observations[cluster.front()].base_from_flange.rotation;
    // The axis of the largest relative rotation defines the arc; every other
    // member must rotate about it (or not at all: a repeated pose).
    Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
    double largest = 0.0;
    for (int i : cluster) {
      Eigen::Vector3d a;
      double angle;
      RelativeRotation(q0, session.observations[i].base_from_flange.rotation, &a, &angle);
      if (angle > largest) {
        largest = angle;
        axis = a;
      }
    }
    if (largest <= options.same_orientation_deg) continue;
    if (axis.z() < 0.0) axis = -axis;
    Arc arc;
    arc.axis_in_base = axis;
    arc.flange_position = session.observations[cluster.front()].base_from_flange.translation;
    bool one_axis = true;
    std::vector<std::pair<double, int>> by_angle;
    for (int i : cluster) {
      const Eigen::Vector3d v = LogSO3(
          (session.observations[i].base_from_flange.rotation * q0.conjugate()).toRotationMatrix());
      const double angle = v.norm();
      if (angle * kRadToDeg > options.same_orientation_deg &&
          !SameAxis(v / angle, axis, options.same_axis_deg)) {
        one_axis = false;
        break;
      }
      by_angle.emplace_back(v.dot(axis) * kRadToDeg, i);
    }
    if (!one_axis) continue;
    std::sort(by_angle.begin(), by_angle.end());
    // Distinct orientations: at least three angles apart.
    int distinct = 1;
    for (size_t k = 1; k < by_angle.size(); ++k)
      if (by_angle[k].first - by_angle[k - 1].first > options.same_orientation_deg) ++distinct;
    if (distinct < 3) continue;
    const double first = by_angle.front().first;
    for (const auto& [angle, i] : by_angle) {
      arc.observations.push_back(i);
      arc.angles_deg.push_back(angle - first);
    }
    arc.span_deg = by_angle.back().first - first;
    arc.vertical = SameAxis(axis, Eigen::Vector3d::UnitZ(), options.vertical_deg);
    arcs.push_back(arc);
  }
  return arcs;
}

}  // namespace

MotionSummary AnalyzeMotions(const Session& session, const MotionOptions& options) {
  CHECK(options.Check());
  MotionSummary summary;
  for (const Tool& tool : session.tools) {
    ToolMotions m;
    m.tool = tool.name;
    for (size_t i = 0; i < session.observations.size(); ++i)
      if (session.observations[i].tool == tool.name) m.observations.push_back(static_cast<int>(i));
    if (m.observations.empty()) continue;

    for (int i : m.observations) {
      const Eigen::Quaterniond& q = session.observations[i].base_from_flange.rotation;
      bool placed = false;
      for (auto& g : m.orientation_groups) {
        if (RotationErrorDeg(session.observations[g.front()].base_from_flange.rotation, q) <=
            options.same_orientation_deg) {
          g.push_back(i);
          placed = true;
          break;
        }
      }
      if (!placed) m.orientation_groups.push_back({i});
    }

    for (const auto& g : m.orientation_groups) {
      for (size_t k = 1; k < g.size(); ++k) {
        const Observation& a = session.observations[g[k - 1]];
        const Observation& b = session.observations[g[k]];
        const Eigen::Vector3d move = b.base_from_flange.translation - a.base_from_flange.translation;
        if (move.norm() <= options.same_position_mm) continue;  // A repeated locate.
        Translation t;
        t.from = g[k - 1];
        t.to = g[k];
        t.flange_move_in_base = move;
        if (a.tcp_in_sensor && b.tcp_in_sensor) t.tcp_move_in_sensor = *b.tcp_in_sensor - *a.tcp_in_sensor;
        m.translations.push_back(t);
      }
    }

    m.arcs = FindArcs(session, m.observations, options);

    const Eigen::Quaterniond& q0 =
        session.observations[m.orientation_groups.front().front()].base_from_flange.rotation;
    for (size_t g = 1; g < m.orientation_groups.size(); ++g) {
      Eigen::Vector3d axis;
      double angle;
      RelativeRotation(q0, session.observations[m.orientation_groups[g].front()].base_from_flange.rotation,
                       &axis, &angle);
      if (axis.z() < 0.0 || (axis.z() == 0.0 && axis.x() + axis.y() < 0.0)) axis = -axis;
      bool known = false;
      for (size_t k = 0; k < m.rotation_axes.size(); ++k) {
        if (SameAxis(m.rotation_axes[k], axis, options.same_axis_deg)) {
          m.rotation_angles_deg[k] = std::max(m.rotation_angles_deg[k], angle);
          known = true;
          break;
        }
      }
      if (!known) {
        m.rotation_axes.push_back(axis);
        m.rotation_angles_deg.push_back(angle);
      }
    }
    summary.tools.push_back(m);
  }
  return summary;
}

}  // namespace beamcal
