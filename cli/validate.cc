// beamcal validate --session=FILE
#include <algorithm>
#include <iostream>
#include <limits>
#include <sstream>

#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/format_util.h"
#include "core/session_io.h"
#include "estimator/conventions.h"
#include "estimator/estimate.h"
#include "estimator/joint_estimator.h"
#include "estimator/motion_analysis.h"
#include "estimator/observability.h"

namespace beamcal::cli {
namespace {

// Motions listed one per line; the rest are counted (a session of 1151 poses
// has 1081 pure translations).
constexpr size_t kListed = 5;

std::string More(size_t count) {
  return count > kListed ? "      ... and " + std::to_string(count - kListed) + " more\n" : "";
}

std::string Describe(const std::string& path, const Session& s, const MotionSummary& motions) {
  std::ostringstream out;
  int located = 0, edges = 0;
  for (const Observation& o : s.observations) {
    located += o.tcp_in_sensor.has_value();
    edges += static_cast<int>(o.edges.size());
  }
  out << "session " << path << ": valid\n";
  if (s.sensor.NumBeams() == 0) {
    out << "  sensor: beams not given (no edges)";
  } else if (!s.sensor.beams.empty()) {
    out << "  sensor: " << s.sensor.beams.size() << " beam lines";
    for (const BeamLine& b : s.sensor.beams)
      out << " (point " << Vec3(b.point, 3) << ", dir " << Vec3(b.direction, 4) << ")";
  } else {
    out << "  sensor: " << s.sensor.beams_deg.size() << " beams at";
    for (double b : s.sensor.beams_deg) out << " " << Fixed(b, 1);
    out << " deg";
  }
  out << ", width " << Fixed(s.sensor.beam_width, 3) << " mm, sensing diameter "
      << Fixed(s.sensor.sensing_diameter, 1) << " mm";
  if (auto sigma = s.sensor.TcpSigma()) out << ", sigma_tcp " << Vec3(*sigma, 4) << " mm";
  if (s.sensor.sigma_edge) out << ", sigma_edge " << Fixed(*s.sensor.sigma_edge, 4) << " mm";
  if (!s.sensor.has_travel) out << ", no axes (fixed beams)";
  if (s.sensor.latency_ms) out << ", latency " << Fixed(*s.sensor.latency_ms, 3) << " ms";
  if (s.robot)
    out << "\n  robot: sigma_p " << Fixed(s.robot->sigma_p, 4) << " mm, sigma_rot "
        << Fixed(s.robot->sigma_rot_deg, 4) << " deg per axis";
  out << "\n  tools:";
  for (const Tool& t : s.tools) {
    out << " " << t.name << " (radius " << Fixed(t.radius, 3) << " mm, ";
    out << (t.offset ? "reference offset " + Vec3(*t.offset, 3) : std::string("offset unknown"))
        << ")";
  }
  out << "\n";
  if (s.priors.sensor_height)
    out << "  priors: sensor_height " << Fixed(s.priors.sensor_height->value, 3) << " +- "
        << Fixed(s.priors.sensor_height->sigma, 3) << " mm\n";
  out << "  observations: " << s.observations.size() << " (" << located << " located TCPs, "
      << edges << " edges)" << (s.truth ? "; has truth" : "") << "\n";
  out << "motions (from the flange poses):\n";
  for (const ToolMotions& m : motions.tools) {
    out << "  " << m.tool << ": " << m.observations.size() << " observations at "
        << m.orientation_groups.size() << " flange orientation(s)\n";
    out << "    pure translations: " << m.translations.size();
    if (!m.translations.empty()) {
      double shortest = std::numeric_limits<double>::infinity(), longest = 0.0;
      for (const Translation& t : m.translations) {
        shortest = std::min(shortest, t.flange_move_in_base.norm());
        longest = std::max(longest, t.flange_move_in_base.norm());
      }
      out << " (flange moves of " << Fixed(shortest, 3) << " to " << Fixed(longest, 3) << " mm)";
    }
    out << "\n";
    size_t listed = 0;
    for (const Translation& t : m.translations) {
      if (listed++ == kListed) break;
      out << "      " << s.observations[t.from].id << " -> " << s.observations[t.to].id << ": "
          << Vec3(t.flange_move_in_base, 3) << " mm in {B}\n";
    }
    out << More(m.translations.size());
    out << "    arcs: " << m.arcs.size() << "\n";
    listed = 0;
    for (const Arc& a : m.arcs) {
      if (listed++ == kListed) break;
      out << "      " << a.observations.size() << " observations about "
          << (a.vertical ? "the vertical " : "") << "axis " << Vec3(a.axis_in_base, 4)
          << " through flange position " << Vec3(a.flange_position, 3) << ", span "
          << Fixed(a.span_deg, 2) << " deg"
          << (a.vertical ? ", family " + std::to_string(a.family) : "") << "\n";
    }
    out << More(m.arcs.size());
    if (m.families > 0) {
      out << "    families of vertical arcs: " << m.families
          << "; reorientations between them: " << m.reorientations.size() << "\n";
      listed = 0;
      for (const Reorientation& r : m.reorientations) {
        if (listed++ == kListed) break;
        out << "      tool tilted by " << Fixed(r.tilt_deg, 2) << " deg between arcs " << r.from_arc
            << " and " << r.to_arc << "\n";
      }
      out << More(m.reorientations.size());
    }
    out << "    rotation axes: " << m.rotation_axes.size() << "\n";
    for (size_t k = 0; k < std::min(kListed, m.rotation_axes.size()); ++k) {
      out << "      " << Vec3(m.rotation_axes[k], 4) << " in {B}, up to "
          << Fixed(m.rotation_angles_deg[k], 2) << " deg\n";
    }
    out << More(m.rotation_axes.size());
  }
  return out.str();
}

// Which unknowns the motions determine: the observability analysis of the
// joint estimate at the initial estimate (from the data's geometry, as
// estimate judges it).
std::string Determination(const Session& s) {
  std::ostringstream out;
  out << "unknowns (sensor rotation and position, each unknown tool offset):\n";
  std::string how;
  const StatusOr<CalibrationParameters> initial = InitialEstimate(s, JointEstimatorOptions(), &how);
  if (!initial.ok()) {
    out << "  not determined: " << initial.status().message() << "\n";
    return out.str();
  }
  CalibrationProblem problem(s, *initial, ProblemOptions::WithNoiseOf(s));
  const StatusOr<Observability> analyzed = AnalyzeObservability(problem, s);
  if (!analyzed.ok()) {
    out << "  not determined: " << analyzed.status().message() << "\n";
    return out.str();
  }
  const Observability& obs = *analyzed;
  out << "  " << obs.rank << " of " << obs.num_parameters
      << " determined (initial estimate: " << how << ")";
  if (obs.complete()) {
    out << ": all; condition number of the scaled Jacobian " << Fixed(obs.condition_number, 1)
        << "\n";
    // With the session's noise (1e-2 mm where it gives none), as estimate warns.
    for (const std::string& w : WeakDirectionsAt(&problem, obs, s, ObservabilityOptions()))
      out << "  warning: " << w << "\n";
  } else {
    out << "\n";
    for (const std::string& u : obs.unobservable) out << "  undetermined: " << u << "\n";
  }
  return out.str();
}

}  // namespace

int RunValidate() {
  if (FLAGS_session.empty()) return Fail(Status::InvalidInput("validate needs --session=FILE"));
  StatusOr<Session> session = ReadSessionFile(FLAGS_session);
  if (!session.ok()) return Fail(session.status());
  for (const std::string& w : session->warnings) std::cerr << "beamcal: warning: " << w << "\n";
  const Status conventions = CheckConventions(*session, FLAGS_session);
  if (!conventions.ok()) return Fail(conventions);
  const MotionSummary motions = AnalyzeMotions(*session);
  std::cout << Describe(FLAGS_session, *session, motions) << Determination(*session);
  return 0;
}

}  // namespace beamcal::cli
