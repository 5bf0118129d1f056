// beamcal demo: the paper's scenario end to end; --device=fixed-beam: the
// search pattern of a fixed-beam unit end to end.
#include <cmath>
#include <functional>
#include <iomanip>
#include <iostream>
#include <random>
#include <sstream>

#include "bench/fixed_beam_trial.h"
#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/format_util.h"
#include "cli/simulation_flags.h"
#include "core/text.h"
#include "estimator/estimate.h"
#include "gflags/gflags.h"
#include "sim/fixed_beam_cell.h"

namespace beamcal::cli {
namespace {

std::string Cell(const std::string& s, int width = 13) {
  std::ostringstream out;
  out << std::setw(width) << s;
  return out.str();
}

// The estimates of one session side by side, one column per method.
class ComparisonTable {
 public:
  ComparisonTable(const Session& session, std::vector<std::string> names,
                  std::vector<StatusOr<CalibrationResult>> results)
      : truth_(*session.truth),
        tool_(session.tools.front().name),
        names_(std::move(names)),
        results_(std::move(results)) {}

  void PrintHeader() const {
    std::cout << Cell("", 24) << Cell("truth");
    for (const std::string& name : names_) std::cout << Cell(name, 19);
    std::cout << "\n";
  }

  // A row of `value` per result ("failed" for a method that failed, "-" for
  // no value), `truth_value` beside them unless NaN.
  void Row(const std::string& name, double truth_value,
           const std::function<double(const CalibrationResult&)>& value, int digits) const {
    std::cout << Cell(name, 24)
              << Cell(std::isfinite(truth_value) ? Fixed(truth_value, digits) : "");
    for (const auto& r : results_)
      std::cout << Cell(r.ok() ? Fixed(value(*r), digits) : "failed", 19);
    std::cout << "\n";
  }

  // Sensor rotation error, tool offset, sensor position and angles.
  void PrintParameters() const {
    const Eigen::Vector3d t = *truth_.Tool(tool_);
    const Eigen::Vector3d zxz = ZxzDegFromRotation(truth_.base_from_sensor.RotationMatrix());
    const char* axes[] = {"x", "y", "z"};
    // The sensor rotation first as its error (one angle); the z-x-z angles
    // trade alpha against gamma at small beta, so they follow for reference.
    Row(
        "sensor rotation err deg", NAN,
        [&](const CalibrationResult& r) { return r.truth_error->sensor_rot_deg; }, 5);
    for (int i = 0; i < 3; ++i)
      Row(
          "tool t_" + std::string(axes[i]) + " in {F} mm", t(i),
          [&](const CalibrationResult& r) { return r.tools[0].offset(i); }, 4);
    for (int i = 0; i < 3; ++i)
      Row(
          std::string("sensor p_") + axes[i] + " in {B} mm", truth_.base_from_sensor.translation(i),
          [&](const CalibrationResult& r) { return r.base_from_sensor.translation(i); }, 4);
    const char* angles[] = {"alpha", "beta", "gamma"};
    for (int i = 0; i < 3; ++i)
      Row(
          std::string("sensor zxz ") + angles[i] + " deg", zxz(i),
          [&](const CalibrationResult& r) {
            return ZxzDegFromRotation(r.base_from_sensor.RotationMatrix())(i);
          },
          4);
  }

  // The errors against the truth, the predicted error and the time.
  void PrintErrors() const {
    std::cout << "errors\n";
    Row(
        "  |dt| mm", NAN,
        [&](const CalibrationResult& r) { return r.truth_error->tool_offset_mm[0].second.norm(); },
        4);
    Row(
        "  sensor position mm", NAN,
        [&](const CalibrationResult& r) { return r.truth_error->sensor_p_mm; }, 4);
    Row(
        "  predicted |dt| 1-sigma", NAN,
        [&](const CalibrationResult& r) {
          double sum = 0.0;
          for (const auto& s : r.tools[0].sigma) {
            if (!s) return std::nan("");
            sum += *s * *s;
          }
          return std::sqrt(sum);
        },
        4);
    Row(
        "  time ms", NAN, [&](const CalibrationResult& r) { return r.time_ms; }, 2);
  }

  void PrintFailures() const {
    for (size_t i = 0; i < results_.size(); ++i)
      if (!results_[i].ok())
        std::cout << names_[i] << " failed: " << results_[i].status().message() << "\n";
  }

 private:
  const Truth& truth_;
  std::string tool_;
  std::vector<std::string> names_;
  std::vector<StatusOr<CalibrationResult>> results_;
};

// The fork cell, its search pattern at --speed-mm-s with --latency-ms (not
// declared in the session) and a latch jitter that puts --sigma-edge along
// the path: classic, joint, and joint estimating the latency.
int RunDemoFixedBeam() {
  for (const Status& s :
       {InRange("--sigma-edge", FLAGS_sigma_edge, 0.0, 1.0, "mm", true), CheckPassSpeed(),
        InRange("--latency-ms", FLAGS_latency_ms, 0.0, 1000.0, "ms")})
    if (!s.ok()) return Fail(s);
  FixedBeamTrialOptions trial;
  trial.speed_mm_s = FLAGS_speed_mm_s;
  trial.latency_ms = FLAGS_latency_ms;
  trial.jitter_ms = 1e3 * FLAGS_sigma_edge / FLAGS_speed_mm_s;
  ForkGeometry fork;
  fork.sigma_edge = trial.SigmaEdgeMm();
  const Scenario scenario = ForkScenario(fork);
  std::cout << "beamcal demo --device=fixed-beam: a fixed fork of " << fork.beams << " beams "
            << Fixed(fork.angle_deg, 0) << " deg apart (" << scenario.name
            << "), the robot passing the tool through them in the standard search pattern at "
            << Fixed(trial.speed_mm_s, 0) << " mm/s;\nsignal latency " << Fixed(trial.latency_ms, 2)
            << " ms (not declared in the session), latch jitter " << Fixed(trial.jitter_ms, 3)
            << " ms (sigma_edge " << Fixed(fork.sigma_edge, 4) << " mm along the path), seed "
            << FLAGS_seed << ".\n\n";
  std::mt19937_64 rng(FLAGS_seed);
  const StatusOr<TrialSession> run = FixedBeamSearch(scenario, trial, &rng);
  if (!run.ok()) return Fail(run.status().WithPrefix("the search pattern stopped"));
  const Session& session = run->session;
  int edges = 0;
  for (const Observation& o : session.observations) edges += static_cast<int>(o.edges.size());
  std::cout << "search pattern: " << run->robot_poses << " passes, " << edges
            << " latched edges, cycle time " << Fixed(run->cycle_time_s, 1) << " s\n\n";

  EstimateOptions classic;
  classic.method = Method::kClassic;
  EstimateOptions joint;
  EstimateOptions joint_latency;
  joint_latency.joint.estimate_latency = true;
  const ComparisonTable table(
      session, {"classic", "joint", "joint +latency"},
      {Estimate(session, classic), Estimate(session, joint), Estimate(session, joint_latency)});
  table.PrintHeader();
  table.PrintParameters();
  table.Row(
      "latency ms", trial.latency_ms,
      [](const CalibrationResult& r) { return r.sensor_latency_ms.value_or(std::nan("")); }, 3);
  table.PrintErrors();
  table.PrintFailures();
  std::cout << "\nclassic: the centre of entry and exit per crossing (FORMAT.md's classic "
               "method); joint: the latched edges at their\nflange poses, latency as declared "
               "(none); joint +latency: the same with --estimate-latency.\n";
  return 0;
}

}  // namespace

int RunDemo() {
  if (FLAGS_device == "fixed-beam") return RunDemoFixedBeam();
  if (FLAGS_device != "actuated")
    return Fail(Status::InvalidInput("--device: \"" + FLAGS_device +
                                     "\" is not one of actuated, fixed-beam"));
  const Status refused =
      RefuseGiven({"speed_mm_s", "latency_ms"}, "is for demo --device=fixed-beam");
  if (!refused.ok()) return Fail(refused);
  // The paper's scenario and sequence (demo takes only --seed and
  // --sigma-edge; the other simulation flags keep their defaults).
  StatusOr<SimulationOptions> parsed = SimulationOptionsFromFlags();
  if (!parsed.ok()) return Fail(parsed.status());
  SimulationOptions options = *parsed;
  std::cout << "beamcal demo: the paper's scenario (Lu et al. 2024, Tables II and III): sensor "
               "z-x-z angles (0.05, 0.08, 30) deg,\nt^B = R_F^B t = (188.426, 233.443, -288.541) "
               "mm in {B} (the tool offset t itself is in {F}, so its signs differ);\nsimulated "
               "actuated cross-beam sensor, sigma_edge "
            << Fixed(options.sigma_edge, 4) << " mm, seed " << options.seed << ".\n\n";
  StatusOr<SimulationRun> run = Simulate(options);
  if (!run.ok()) return Fail(run.status());
  if (!run->procedure.status.ok())
    return Fail(run->procedure.status.WithPrefix("the paper plan stopped"));
  const Session& session = run->trial.session;
  std::cout << "paper sequence: " << run->trial.robot_poses << " robot poses, "
            << run->trial.locates << " locates, cycle time " << Fixed(run->trial.cycle_time_s, 1)
            << " s\n\n";

  const std::vector<Method> methods = {Method::kClosedForm, Method::kClosedFormHyper,
                                       Method::kLinear, Method::kJoint, Method::kJointEdges};
  std::vector<std::string> names;
  std::vector<StatusOr<CalibrationResult>> results;
  for (Method m : methods) {
    EstimateOptions eo;
    eo.method = m;
    names.push_back(MethodName(m));
    results.push_back(Estimate(session, eo));
  }
  const ComparisonTable table(session, names, std::move(results));
  table.PrintHeader();
  table.PrintParameters();
  table.PrintErrors();
  table.PrintFailures();

  // The same cell with the minimal plan, for comparison.
  options.procedure.plan = PlanKind::kMinimal;
  StatusOr<SimulationRun> minimal = Simulate(options);
  if (minimal.ok() && minimal->procedure.status.ok()) {
    EstimateOptions eo;
    const StatusOr<CalibrationResult> joint = Estimate(minimal->trial.session, eo);
    std::cout << "\nminimal sequence on the same cell: " << minimal->trial.robot_poses
              << " robot poses, " << minimal->trial.locates << " locates, cycle time "
              << Fixed(minimal->trial.cycle_time_s, 1) << " s; joint |dt| "
              << (joint.ok() ? Fixed(joint->truth_error->tool_offset_mm[0].second.norm(), 4) + " mm"
                             : "failed")
              << "\n";
  }
  return 0;
}

}  // namespace beamcal::cli
