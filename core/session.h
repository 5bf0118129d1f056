// What one calibration run recorded (FORMAT.md, beamcal-session v1) and what
// an estimator returns (beamcal-result v1). Plain data; reading and writing is
// in session_io.h.
#ifndef BEAMCAL_CORE_SESSION_H_
#define BEAMCAL_CORE_SESSION_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/geometry.h"

namespace beamcal {

struct AxisRange {
  double min = 0.0;
  double max = 0.0;
  bool Contains(double v) const { return v >= min && v <= max; }
};

// Axis limits of the sensor (mm, and degrees for theta).
struct Travel {
  AxisRange x{-52.5, 52.5};
  AxisRange y{-52.5, 52.5};
  AxisRange z{0.0, 150.0};
  AxisRange theta_deg{-360.0, 360.0};

  bool Contains(const SensorAxes& q) const {
    return x.Contains(q.x) && y.Contains(q.y) && z.Contains(q.z) && theta_deg.Contains(q.theta_deg);
  }
};

// A beam's centre line in {R}: through `point`, along the unit vector
// `direction` (file key "dir").
struct BeamLine {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();
};

// The beam of beams_deg `deg`: through R's origin along (cos a, sin a, 0).
BeamLine BeamLineAtDeg(double deg);

struct SensorSpec {
  // Direction of each beam in {R}'s xy-plane, from x_R; all pass through R's origin.
  std::vector<double> beams_deg{45.0, 135.0};
  // General beam lines (FORMAT.md, fixed-beam sensors: `sensor.beams`), in
  // place of beams_deg when not empty.
  std::vector<BeamLine> beams;
  double beam_width = 0.0;
  double sensing_diameter = 210.0;
  Travel travel;
  // False for a sensor without `travel` (a fixed-beam unit): it has no axes,
  // and every absent `axes` means q = 0.
  bool has_travel = true;
  // A known signal latency (ms): a latched flange position is the position
  // at the true transition plus flange_velocity * latency.
  std::optional<double> latency_ms;
  // 1-sigma of each located TCP coordinate, mm. sigma_tcp_xyz (an optional
  // extension of FORMAT.md) gives one value per axis of {S} and wins over it.
  std::optional<double> sigma_tcp;
  std::optional<Eigen::Vector3d> sigma_tcp_xyz;
  // 1-sigma of one edge position along its scan, mm.
  std::optional<double> sigma_edge;

  // Per-axis sigma of a located TCP, if the session gives one.
  std::optional<Eigen::Vector3d> TcpSigma() const {
    if (sigma_tcp_xyz) return sigma_tcp_xyz;
    if (sigma_tcp) return Eigen::Vector3d::Constant(*sigma_tcp);
    return std::nullopt;
  }
  // Radius of the central circle the TCP must stay in: that circle's
  // diameter is half the sensing diameter (52.5 mm for 210 mm).
  double CentralCircleRadius() const { return sensing_diameter / 4.0; }

  // The number of beams and beam k's line, from `beams` or beams_deg (point
  // 0, dir (cos a, sin a, 0)).
  int NumBeams() const { return static_cast<int>(beams.empty() ? beams_deg.size() : beams.size()); }
  BeamLine Beam(int k) const;
};

// A ball-nosed pin: sphere of `radius` centred on the TCP, shank of the same
// radius. A tool with an offset is a reference tool of known TCP in {F}.
struct Tool {
  std::string name;
  double radius = 0.0;
  std::optional<Eigen::Vector3d> offset;
};

struct HeightPrior {
  double value = 0.0;  // p_S^B z, mm.
  double sigma = 0.0;
};

struct Priors {
  std::optional<HeightPrior> sensor_height;
};

// The axis an edge was recorded on (optional `scan` field, an extension of
// FORMAT.md). Known, it lets an estimator whiten an edge along its scan.
enum class ScanAxis { kUnknown, kX, kY, kZ, kTheta };
const char* ScanAxisName(ScanAxis axis);  // "x", "y", "z", "theta", "".

// A beam state change: at sensor axes `axes`, beam `beam` became blocked
// (true) or clear (false). On a fixed-beam unit the robot moves: the flange
// pose latched at the transition, and the flange's linear velocity in {B}
// (mm/s) there.
struct Edge {
  int beam = 0;
  bool blocked = false;
  SensorAxes axes;
  ScanAxis scan = ScanAxis::kUnknown;
  std::optional<Pose> base_from_flange;
  std::optional<Eigen::Vector3d> flange_velocity;
};

// The robot's pose noise (optional `robot` field, an extension of FORMAT.md):
// the 1-sigma per axis of {B} of the reached flange pose about the logged
// one, a left perturbation H = (Exp(dtheta) R_F, p_F + dp). 0 is an exact
// robot.
struct RobotNoise {
  // Plausible repeatability: below the low ends a value is more likely in
  // another unit (metres for sigma_p, radians for sigma_rot_deg) than a
  // robot's; above the high ends it is not a repeatability (a micrometre
  // value written as mm, or the robot's absolute accuracy).
  static constexpr double kMinSigmaMm = 1e-4;
  static constexpr double kMaxSigmaMm = 5.0;
  static constexpr double kMinSigmaDeg = 1e-4;
  static constexpr double kMaxSigmaDeg = 1.0;

  double sigma_p = 0.0;        // mm, per axis of dp.
  double sigma_rot_deg = 0.0;  // deg, per axis of dtheta.

  bool IsZero() const { return sigma_p == 0.0 && sigma_rot_deg == 0.0; }
};

// One TCP location.
struct Observation {
  std::string id;
  std::string tool;   // Filled in by the reader when the session has one tool.
  std::string stage;  // Free label; estimators never rely on it.
  // The flange pose when the TCP was located. An observation whose every
  // edge has its own latched flange may have none (has_flange false); it
  // then holds the first edge's.
  Pose base_from_flange;
  bool has_flange = true;
  std::optional<SensorAxes> axes;
  std::optional<Eigen::Vector3d> tcp_in_sensor;
  std::vector<Edge> edges;
  std::optional<RobotNoise> robot;  // Wins over the session's (a controller's own report).
};

struct Truth {
  Pose base_from_sensor;
  std::vector<std::pair<std::string, Eigen::Vector3d>> tcp_in_flange;  // By tool.

  const Eigen::Vector3d* Tool(const std::string& name) const {
    for (const auto& [n, t] : tcp_in_flange)
      if (n == name) return &t;
    return nullptr;
  }
};

// What a fixed-beam run aims its passes with (optional `nominal` field, an
// extension of FORMAT.md; docs/FORMAT_NOTES.md): tool offsets as the user
// knows them (a drawing; estimated all the same, unlike a tool's `offset`),
// and the sensor's pose in {B} the passes were laid out for (`run` writes it
// at the first start, so that a resumed run lays out the same passes).
// Estimators use it only to start a fixed-beam session the classic method
// cannot start.
struct Nominal {
  std::optional<Pose> base_from_sensor;
  std::vector<std::pair<std::string, Eigen::Vector3d>> tcp_in_flange;  // By tool.

  const Eigen::Vector3d* Tool(const std::string& name) const {
    for (const auto& [n, t] : tcp_in_flange)
      if (n == name) return &t;
    return nullptr;
  }
};

struct Session {
  SensorSpec sensor;
  std::vector<Tool> tools;  // In file order.
  Priors priors;
  std::optional<RobotNoise> robot;
  std::vector<Observation> observations;
  std::optional<Truth> truth;
  std::optional<Nominal> nominal;
  // What the reader noticed without refusing the file (an unknown key and the
  // nearest known one, ...); carried into the result's warnings.
  std::vector<std::string> warnings;

  const beamcal::Tool* FindTool(const std::string& name) const {
    for (const auto& t : tools)
      if (t.name == name) return &t;
    return nullptr;
  }
  // The robot noise of observation `o`: its own, else the session's, else an
  // exact robot.
  RobotNoise RobotNoiseOf(const Observation& o) const {
    if (o.robot) return *o.robot;
    return robot.value_or(RobotNoise());
  }
  // Whether any observation has robot noise above 0.
  bool HasRobotNoise() const {
    for (const Observation& o : observations)
      if (!RobotNoiseOf(o).IsZero()) return true;
    return false;
  }
};

// ---------------------------------------------------------------------------
// Result file (beamcal-result v1).

struct ToolResult {
  std::string name;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // t, TCP in {F}.
  // 1-sigma per component; nullopt where the data do not determine it.
  std::optional<double> sigma[3];
  bool reference = false;        // Known offset, held constant.
  std::optional<double> radius;  // Estimated ball radius, if estimated.
  std::optional<double> radius_sigma;
};

struct ResidualSummary {
  int count = 0;                      // Scalar residual components used.
  double rms = 0.0;                   // mm.
  double max = 0.0;                   // mm.
  std::vector<std::string> outliers;  // Observation ids.
};

// The residual of one observation in the final fit (FORMAT.md, Additions:
// residuals.per_observation), in session order.
struct ObservationResidual {
  std::string id;
  std::optional<Eigen::Vector3d> tcp_mm;  // Measured minus predicted located TCP in {S}.
  std::vector<double> edges_mm;           // Each edge's residual along its scan; empty without.
  double whitened = 0.0;                  // Root of the whitened squared residual.
  bool outlier = false;
};

// Where a result came from (FORMAT.md, Additions: provenance).
struct Provenance {
  std::string beamcal;         // "VERSION (git COMMIT)".
  std::string session_file;    // Base name of the session file.
  std::string session_sha256;  // Of the session file's bytes.
  std::string created_utc;     // "2026-12-16T12:00:00Z".
  std::string command;         // The command line.
};

struct TruthError {
  std::vector<std::pair<std::string, Eigen::Vector3d>> tool_offset_mm;
  double sensor_p_mm = 0.0;
  double sensor_rot_deg = 0.0;
};

struct CalibrationResult {
  std::string method;
  Pose base_from_sensor;
  std::optional<double> sensor_p_sigma[3];        // mm.
  std::optional<double> sensor_rot_sigma_deg[3];  // About x, y, z of {B}.
  std::vector<ToolResult> tools;
  // Covariance in mm and radians, in the order of `covariance_labels`
  // (rot_x, rot_y, rot_z, p_x, p_y, p_z, <tool>.x, ...). Entries of
  // undetermined parameters are not meaningful: `determined` says which.
  std::vector<std::string> covariance_labels;
  Eigen::MatrixXd covariance;
  std::vector<bool> determined;
  ResidualSummary residuals;
  std::vector<ObservationResidual> per_observation;  // Empty: not written.
  // Sentences for what holds the result back without refusing it.
  std::vector<std::string> warnings;
  std::optional<Provenance> provenance;
  int rank = 0;
  std::vector<std::string> unobservable;
  int iterations = 0;
  std::string termination;
  double time_ms = 0.0;
  std::optional<TruthError> truth_error;
  // The signal latency of latched edges where it was estimated, ms, and its
  // 1-sigma (nullopt where undetermined).
  std::optional<double> sensor_latency_ms;
  std::optional<double> sensor_latency_sigma_ms;
  // Free-form notes of the method (e.g. which height source a closed form
  // used); written under "notes".
  std::vector<std::pair<std::string, std::string>> notes;
};

// Fills result.truth_error from the session's truth, if it has one.
void AddTruthError(const Session& session, CalibrationResult* result);

}  // namespace beamcal

#endif  // BEAMCAL_CORE_SESSION_H_
