// The simulated fixed-beam unit (FORMAT.md, "Fixed-beam sensors"): a fork of
// two or more through-beams that stay put, and the robot moving the capsule
// tool through them in straight passes at a set speed while the controller
// latches the flange pose at every beam transition: the `pass` operation of
// the driver protocol. The physics: each transition is where the capsule
// (ball at the TCP, shank to the flange origin, radius plus half the beam
// width) meets the beam's centre line along the straight path, solved from
// the geometry (closed-form line-segment distance, convex along a
// translation: golden section and bracketing, sim/bracketing.h). Latched
// poses come late by the latency, jittered in time, and off by the robot's
// path noise.
#ifndef BEAMCAL_SIM_FIXED_BEAM_CELL_H_
#define BEAMCAL_SIM_FIXED_BEAM_CELL_H_

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "core/cell.h"
#include "core/geometry.h"
#include "core/session.h"
#include "core/status.h"
#include "sim/scenario.h"

namespace beamcal {

// A fork: beam 0 along x of {S} through its origin, beam k > 0 turned by
// k * angle_deg about z of {S}, raised by k * plane_gap_mm (0: one plane).
struct ForkGeometry {
  int beams = 2;
  double angle_deg = 90.0;
  double plane_gap_mm = 0.0;
  double beam_width = 0.0;   // mm; the tool's radius grows by half of it.
  double sigma_edge = 0.01;  // Declared in the session (mm along the path); 0: none declared.
};

// The fork's cell: a fixed sensor pose, one tool "pin" of radius 1.5 mm on a
// 160 mm offset leaning off the flange axis, the fork's beams; no travel.
Scenario ForkScenario(const ForkGeometry& fork);

// A random fork cell: the sensor placed and turned as RandomScenario's but
// with x of {S} within 90 deg of x of {B} (a fork symmetric under a half
// turn about z determines its frame only up to it; the classic method takes
// that convention), a tool 100-300 mm long leaning up to 20 deg, radius
// 0.5-3 mm.
Scenario RandomForkScenario(const ForkGeometry& fork, std::mt19937_64* rng);

struct FixedBeamCellOptions {
  // The latch comes late by latency_ms (the latched position is the true
  // one plus velocity * latency); each latch time is off by N(0, jitter_ms)
  // more; the latched position is off by N(0, path_mm) per axis of {B} (the
  // robot's path repeatability). >= 0.
  double latency_ms = 0.0;
  double jitter_ms = 0.0;
  double path_mm = 0.0;
  // Time accounting: moves between passes at approach_speed_mm_s, and a
  // settle time before each pass. > 0, >= 0.
  double approach_speed_mm_s = 250.0;
  double settle_s = 0.2;

  Status Check() const;
};

class FixedBeamCell : public PassCell {
 public:
  // The cell of `scenario` (no travel, beams from sensor.beams or
  // beams_deg) with its first tool mounted. All randomness comes from `rng`,
  // which must outlive the cell.
  static StatusOr<std::unique_ptr<FixedBeamCell>> Create(const Scenario& scenario,
                                                         const FixedBeamCellOptions& options,
                                                         std::mt19937_64* rng);

  // The straight flange move from `from` to `to` (the same orientation) at
  // speed_mm_s, and every beam transition on the way in the order met, each
  // with its latched flange pose and the flange velocity. InvalidInput for a
  // pass that turns the flange, has no length or no positive speed.
  StatusOr<std::vector<Edge>> Pass(const Pose& from, const Pose& to, double speed_mm_s) override;

  double ElapsedSeconds() const override { return elapsed_s_; }
  const Scenario& scenario() const { return scenario_; }
  const FixedBeamCellOptions& options() const { return options_; }

 private:
  FixedBeamCell(const Scenario& scenario, const FixedBeamCellOptions& options, std::mt19937_64* rng)
      : scenario_(scenario), options_(options), rng_(rng) {}

  Scenario scenario_;
  FixedBeamCellOptions options_;
  std::mt19937_64* rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  Eigen::Vector3d flange_position_ = Eigen::Vector3d::Zero();
  bool moved_ = false;
  double elapsed_s_ = 0.0;
};

// The path noise of `cell` is the robot's repeatability at each latch, a
// shift of the latched position alone: a session of the cell declares it as
// robot.sigma_p (nothing for none).
void DeclarePathNoise(const FixedBeamCellOptions& cell, Session* session);

// The standard search pattern of these units. Per tool orientation (the
// shank's direction in {S}, from the TCP up to the flange): straight passes
// across the beams with the TCP depths_mm below the fork's centre, at
// offsets_mm beside it (across the pass direction, horizontal in {S}), span_mm each way; both
// ways when two_way; crossing line j at speeds_mm_s[j % size]. Then the tip:
// along the shank from tip_travel_mm below the centre to as far above it,
// until the beams clear (0: no tip search).
struct SearchPattern {
  std::vector<Eigen::Vector3d> shanks_in_sensor{
      {0.0, 0.0, 1.0}, {0.35, 0.0, 1.0}, {0.0, -0.35, 1.0}, {-0.25, 0.25, 1.0}};
  std::vector<double> spins_deg{0.0, 0.0, 45.0, 115.0};  // One per shank.
  std::vector<double> depths_mm{8.0, 20.0};
  std::vector<double> offsets_mm{-3.0, 4.0};
  double span_mm = 25.0;
  std::vector<double> speeds_mm_s{100.0};
  bool two_way = true;
  double tip_travel_mm = 15.0;
  // Absent: ForkPassDirection's.
  std::optional<Eigen::Vector3d> pass_direction_in_sensor;

  Status Check() const;
};

// The fork's centre in {S}: the midpoint of the closest approach of beams 0
// and 1 (beam 0's point for parallel beams or a single beam).
Eigen::Vector3d ForkCentre(const SensorSpec& sensor);

// The pass direction across the fork: in the xy-plane of {S}, normal to the
// bisector of the acute angle between beams 0 and 1 (normal to beam 0 alone
// for one beam or parallel beams), so that a pass meets both at the same
// angle.
Eigen::Vector3d ForkPassDirection(const SensorSpec& sensor);

// One straight pass, as flange poses in {B} (same rotation).
struct PlannedPass {
  Pose from;
  Pose to;
  double speed_mm_s = 100.0;
  std::string stage;  // "cross" or "tip"
};

// The pattern's passes laid out for a nominal cell: the sensor's beams, its
// pose in {B} and the tool offset the passes are aimed with (the truth in
// simulation, the nominal values on a real cell).
StatusOr<std::vector<PlannedPass>> SearchPatternPasses(const SearchPattern& pattern,
                                                       const SensorSpec& sensor,
                                                       const Pose& base_from_sensor,
                                                       const Eigen::Vector3d& tcp_in_flange);

// k of an observation id "p<k>" (RunPasses' names), none for another id.
std::optional<int> PassIndex(const std::string& id);

// Runs `passes` on `cell` in order; appends to `session` one observation per
// pass that met a beam: id "p<k>" with k = first_index + the pass's index,
// tool `tool`, stage, edges, base_from_flange the first edge's flange,
// has_flange false. A pass whose id the session already holds is not run
// (a resumed run: the log has it). `after_pass` (may be empty) is called
// after every pass run with the session so far (a run log saves it there);
// a non-OK status from it stops the run.
Status RunPasses(const std::vector<PlannedPass>& passes, const std::string& tool, PassCell* cell,
                 Session* session, int first_index = 0,
                 const std::function<Status(const Session&)>& after_pass = {});

// The session of the pattern run on `cell`: one observation per pass with
// its edges (a pass that met no beam gives none), the scenario's sensor,
// tools and truth, the cell's path noise (DeclarePathNoise). SearchPatternPasses at the scenario's
// truth, then RunPasses.
StatusOr<Session> RunSearchPattern(const SearchPattern& pattern, FixedBeamCell* cell);

}  // namespace beamcal

#endif  // BEAMCAL_SIM_FIXED_BEAM_CELL_H_
