// The cells the simulator, the tests and the benchmark run on: the paper's
// scenario (Tables II and III) and random ones.
#ifndef BEAMCAL_SIM_SCENARIO_H_
#define BEAMCAL_SIM_SCENARIO_H_

#include <Eigen/Core>
#include <random>
#include <string>
#include <vector>

#include "core/geometry.h"
#include "core/session.h"

namespace beamcal {

struct ToolTruth {
  std::string name;
  double radius = 0.6;                                      // Ball radius, mm.
  Eigen::Vector3d tcp_in_flange = Eigen::Vector3d::Zero();  // t, mm.
  bool reference = false;  // A reference tool: its offset is given in the session.
};

// The truth of a cell and where a calibration starts.
struct Scenario {
  std::string name;
  SensorSpec sensor;
  Pose base_from_sensor;         // H_S^B.
  std::vector<ToolTruth> tools;  // The first is mounted at the start.
  // Flange pose at the start: the first tool's TCP sits near the beam crossing
  // of the sensor at start_axes.
  Pose start_base_from_flange;
  SensorAxes start_axes;

  // The session header for this cell: sensor, tools (reference offsets only),
  // and the truth.
  Session SessionSkeleton() const;
};

// The paper's simulation (Section IV): R_S^B with z-x-z angles
// (0.05, 0.08, 30) deg; t^B = (188.426, 233.443, -288.541) mm at the start
// orientation (flange z down, R_F^B = Rx(180 deg)), so t = (188.426, -233.443,
// 288.541) in {F}. One tool "torch" of radius 0.6 mm; beams at 45 and 135 deg.
// The paper's edge noise, 0.03 mm, read as 3 sigma.
inline constexpr double kPaperSigmaEdgeMm = 0.01;
Scenario PaperScenario(double sigma_edge = kPaperSigmaEdgeMm);

// A random cell: sensor tilted up to 1.5 deg with any yaw, placed within
// +-100 mm of (600, 150, 250); one tool 150-450 mm long leaning up to 45 deg
// from the flange axis (planar offset at most 300 mm); the start TCP up to
// 20 mm (planar) from the beam crossing.
Scenario RandomScenario(std::mt19937_64* rng, double sigma_edge = 0.01);

// The flange pose that puts the TCP of a tool with offset tcp_in_flange at
// tcp_in_sensor, with the tool's shank (from the TCP to the flange origin)
// along shank_in_sensor, turned by spin_rad about the shank.
Pose FlangePoseForTcp(const Pose& base_from_sensor, const Eigen::Vector3d& tcp_in_flange,
                      const Eigen::Vector3d& tcp_in_sensor, const Eigen::Vector3d& shank_in_sensor,
                      double spin_rad = 0.0);

// Paper constants, for tables and tests.
inline const Eigen::Vector3d kPaperSensorZxzDeg(0.05, 0.08, 30.0);
inline const Eigen::Vector3d kPaperToolInBase(188.426, 233.443, -288.541);

}  // namespace beamcal

#endif  // BEAMCAL_SIM_SCENARIO_H_
