// The robot cell as the calibration procedure sees it: a robot flange moved to
// commanded poses, and an actuated laser cross-beam sensor with four axes
// q = (x, y, z, theta) and its beams. sim/ implements it for the simulator,
// driver/ for a real cell over the driver protocol (FORMAT.md, "Running a
// cell"). Declared in core/ so that motions/ (the procedure), locate/, sim/
// and driver/ all depend on core only (DESIGN.md).
#ifndef BEAMCAL_CORE_CELL_H_
#define BEAMCAL_CORE_CELL_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/session.h"
#include "core/status.h"

namespace beamcal {

// What the locate routine is asked to do.
struct LocateRequest {
  // Where the TCP is expected, in {S} (the procedure's prediction). Absent: a
  // blind search around the current sensor axes.
  std::optional<Eigen::Vector3d> expected_tcp_in_sensor;
  // How far from the expectation the routine searches: planar radius and
  // height range, mm.
  double search_radius_mm = 20.0;
  double search_height_mm = 30.0;
  // Scan each way twice (forward and back) so that beam latency cancels.
  bool two_way = false;
};

enum class LocateError {
  kNone,
  kNotFound,              // No interruption within the search range.
  kOutsideCentralCircle,  // The TCP lies outside the central circle.
  kOutOfTravel,           // Locating would need a sensor move outside the travel.
  kSpuriousInterruption,  // Interruptions that do not fit the tool, even after a rescan.
  kDeviceFault,           // The cell failed an operation or answered inconsistently.
  kUnusableSetup,         // The routine cannot work with these options, tool or sensor.
};

struct LocateResult {
  LocateError error = LocateError::kNone;
  std::string message;  // Why, when error != kNone; then nothing below is valid.

  Eigen::Vector3d tcp_in_sensor = Eigen::Vector3d::Zero();
  SensorAxes axes;            // Sensor axes at which the TCP was located.
  std::vector<Edge> edges;    // Every beam state change of the scans used, with its axes.
  double duration_s = 0.0;    // Time the routine took.
  int spurious_rejected = 0;  // Interruptions recognised as spurious and dropped.

  bool ok() const { return error == LocateError::kNone; }
};

// The observation of a successful locate: flange pose, axes, tcp_S and the
// recorded edges. Fails (InvalidInput) for a failed locate, so a session only
// ever receives valid observations.
StatusOr<Observation> ObservationFromLocate(const LocateResult& result,
                                            const Pose& base_from_flange, const std::string& id,
                                            const std::string& tool, const std::string& stage);

class Cell {
 public:
  virtual ~Cell() = default;

  // The sensor's specification (beams, width, travel, sigmas).
  virtual const SensorSpec& sensor() const = 0;
  // The tools that can be mounted (name and radius; offsets unknown to the cell).
  virtual const std::vector<Tool>& tools() const = 0;

  // Robot. A move the cell refuses (unreachable, collision) returns an error
  // and leaves the flange where it was.
  virtual Status MountTool(const std::string& name) = 0;
  virtual Status MoveFlange(const Pose& base_from_flange) = 0;
  virtual Pose FlangePose() const = 0;

  // Sensor axes. A move outside the travel is refused with an error, never
  // clipped.
  virtual Status MoveAxes(const SensorAxes& q) = 0;
  virtual SensorAxes Axes() const = 0;
  // Blocked state of each beam at rest. Fails when the device cannot say.
  virtual StatusOr<std::vector<bool>> ReadBeams() = 0;
  // Moves one axis at constant scan speed from its current position to `to`
  // (mm, or degrees for theta) and returns every beam state change on the way.
  virtual StatusOr<std::vector<Edge>> Scan(ScanAxis axis, double to) = 0;

  // Whether the device runs a locate routine of its own (a driver with the
  // capability `locate`). Otherwise the procedure runs locate/'s routine
  // over the operations above.
  virtual bool HasOwnLocate() const { return false; }
  // The device's locate routine for the mounted tool; only called when
  // HasOwnLocate(). The default says there is none.
  virtual LocateResult Locate(const LocateRequest& request);

  // Time since the cell was created, s: robot moves, settling, sensor moves,
  // scans.
  virtual double ElapsedSeconds() const = 0;
};

// A fixed-beam unit (FORMAT.md "Fixed-beam sensors", the driver's `pass`
// request): the robot moves the flange straight from `from` to `to` (same
// orientation) at speed_mm_s and the controller latches every beam
// transition on the way, in the order met.
class PassCell {
 public:
  virtual ~PassCell() = default;
  virtual StatusOr<std::vector<Edge>> Pass(const Pose& from, const Pose& to, double speed_mm_s) = 0;
  virtual double ElapsedSeconds() const = 0;
};

}  // namespace beamcal

#endif  // BEAMCAL_CORE_CELL_H_
