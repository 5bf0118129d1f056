// beamcal demo: the paper's scenario end to end.
#include <cmath>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/format_util.h"
#include "cli/simulation_flags.h"
#include "estimator/estimate.h"

namespace beamcal::cli {
namespace {

std::string Cell(const std::string& s, int width = 13) {
  std::ostringstream out;
  out << std::setw(width) << s;
  return out.str();
}

}  // namespace

int RunDemo() {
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
  const Truth& truth = *session.truth;
  const std::string tool = session.tools.front().name;
  std::cout << "paper sequence: " << run->trial.robot_poses << " robot poses, "
            << run->trial.locates << " locates, cycle time " << Fixed(run->trial.cycle_time_s, 1)
            << " s\n\n";

  const std::vector<Method> methods = {Method::kClosedForm, Method::kClosedFormHyper,
                                       Method::kLinear, Method::kJoint, Method::kJointEdges};
  std::vector<StatusOr<CalibrationResult>> results;
  for (Method m : methods) {
    EstimateOptions eo;
    eo.method = m;
    results.push_back(Estimate(session, eo));
  }
  std::cout << Cell("", 24) << Cell("truth");
  for (Method m : methods) std::cout << Cell(MethodName(m), 19);
  std::cout << "\n";
  auto row = [&](const std::string& name, double truth_value, auto value, int digits) {
    std::cout << Cell(name, 24)
              << Cell(std::isfinite(truth_value) ? Fixed(truth_value, digits) : "");
    for (const auto& r : results)
      std::cout << Cell(r.ok() ? Fixed(value(*r), digits) : "failed", 19);
    std::cout << "\n";
  };
  const Eigen::Vector3d t = *truth.Tool(tool);
  const Eigen::Vector3d zxz = ZxzDegFromRotation(truth.base_from_sensor.RotationMatrix());
  const char* axes[] = {"x", "y", "z"};
  // The sensor rotation first as its error (one angle); the z-x-z angles
  // trade alpha against gamma at small beta, so they follow for reference.
  row(
      "sensor rotation err deg", NAN,
      [&](const CalibrationResult& r) { return r.truth_error->sensor_rot_deg; }, 5);
  for (int i = 0; i < 3; ++i)
    row(
        "tool t_" + std::string(axes[i]) + " in {F} mm", t(i),
        [&](const CalibrationResult& r) { return r.tools[0].offset(i); }, 4);
  for (int i = 0; i < 3; ++i)
    row(
        std::string("sensor p_") + axes[i] + " in {B} mm", truth.base_from_sensor.translation(i),
        [&](const CalibrationResult& r) { return r.base_from_sensor.translation(i); }, 4);
  const char* angles[] = {"alpha", "beta", "gamma"};
  for (int i = 0; i < 3; ++i)
    row(
        std::string("sensor zxz ") + angles[i] + " deg", zxz(i),
        [&](const CalibrationResult& r) {
          return ZxzDegFromRotation(r.base_from_sensor.RotationMatrix())(i);
        },
        4);
  std::cout << "errors\n";
  row(
      "  |dt| mm", NAN,
      [&](const CalibrationResult& r) { return r.truth_error->tool_offset_mm[0].second.norm(); },
      4);
  row(
      "  sensor position mm", NAN,
      [&](const CalibrationResult& r) { return r.truth_error->sensor_p_mm; }, 4);
  row(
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
  row(
      "  time ms", NAN, [&](const CalibrationResult& r) { return r.time_ms; }, 2);
  for (size_t i = 0; i < results.size(); ++i)
    if (!results[i].ok())
      std::cout << MethodName(methods[i]) << " failed: " << results[i].status().message() << "\n";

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
