// beamcal simulate --device=fixed-beam ... --out=FILE: the search pattern of
// a simulated fixed-beam unit (sim/fixed_beam_cell.h), or with
// --plan=minimal the planner's adaptive run (motions/fixed_beam_plan.h).
#include <cmath>
#include <iostream>
#include <random>
#include <string>

#include "cli/commands.h"
#include "cli/fixed_beam_flags.h"
#include "cli/flags.h"
#include "cli/format_util.h"
#include "cli/output.h"
#include "core/session_io.h"
#include "core/text.h"
#include "gflags/gflags.h"
#include "motions/fixed_beam_plan.h"
#include "motions/fixed_beam_run.h"
#include "sim/fixed_beam_cell.h"

namespace beamcal::cli {
namespace {

// The actuated sensor's flags that mean nothing for a fixed-beam unit.
Status RefuseActuatedFlags() {
  return RefuseGiven(
      {"two_way", "spurious", "robot_mm", "robot_deg", "calibration", "tool_shift", "sensor_shift"},
      "is for the actuated sensor, not --device=fixed-beam (its noise: "
      "--jitter-ms, --path-mm)");
}

}  // namespace

StatusOr<FixedBeamRun> FixedBeamRunFromFlags() {
  BEAMCAL_RETURN_IF_ERROR(RefuseActuatedFlags());
  if (FLAGS_scenario != "paper" && FLAGS_scenario != "random")
    return Status::InvalidInput("--scenario: \"" + FLAGS_scenario +
                                "\" is not one of paper, random");
  BEAMCAL_RETURN_IF_ERROR(InRange("--sigma-edge", FLAGS_sigma_edge, 0.0, 1.0, "mm"));
  BEAMCAL_RETURN_IF_ERROR(InRange("--beam-width", FLAGS_beam_width, 0.0, 10.0, "mm"));
  BEAMCAL_RETURN_IF_ERROR(InRange("--latency-ms", FLAGS_latency_ms, 0.0, 1000.0, "ms"));
  BEAMCAL_RETURN_IF_ERROR(InRange("--jitter-ms", FLAGS_jitter_ms, 0.0, 100.0, "ms"));
  // The path noise is declared as the session's robot noise, so it is 0 or
  // in the reader's range of a repeatability.
  if (FLAGS_path_mm != 0.0)
    BEAMCAL_RETURN_IF_ERROR(InRange("--path-mm", FLAGS_path_mm, RobotNoise::kMinSigmaMm,
                                    RobotNoise::kMaxSigmaMm, "mm (or 0)"));
  BEAMCAL_RETURN_IF_ERROR(InRange("--fork-beams", FLAGS_fork_beams, 2, 8, "beams"));
  BEAMCAL_RETURN_IF_ERROR(InRange("--fork-gap-mm", FLAGS_fork_gap_mm, 0.0, 50.0, "mm"));
  BEAMCAL_RETURN_IF_ERROR(CheckPassSpeed());
  if (!(FLAGS_fork_angle_deg > 0.0 && FLAGS_fork_angle_deg < 180.0))
    return Status::InvalidInput("--fork-angle-deg: " + FormatNumber("%g", FLAGS_fork_angle_deg) +
                                " is not in (0, 180) deg");
  FixedBeamRun run;
  run.fork.beams = FLAGS_fork_beams;
  run.fork.angle_deg = FLAGS_fork_angle_deg;
  run.fork.plane_gap_mm = FLAGS_fork_gap_mm;
  run.fork.beam_width = FLAGS_beam_width;
  run.fork.sigma_edge = FLAGS_sigma_edge;
  run.cell.latency_ms = FLAGS_latency_ms;
  run.cell.jitter_ms = FLAGS_jitter_ms;
  run.cell.path_mm = FLAGS_path_mm;
  run.pattern.speeds_mm_s = {FLAGS_speed_mm_s};
  // --plan's default (paper) is the standard pattern here.
  if (FLAGS_plan != "paper" && FLAGS_plan != "standard" && FLAGS_plan != "minimal")
    return Status::InvalidInput("--plan: \"" + FLAGS_plan +
                                "\" is not one of standard, minimal for --device=fixed-beam");
  run.minimal = FLAGS_plan == "minimal";
  if (!run.minimal)
    BEAMCAL_RETURN_IF_ERROR(
        RefuseGiven({"target_mm", "estimate_latency", "sensor_rot_sigma_deg", "sensor_p_sigma_mm"},
                    "plans the passes: it needs --plan=minimal"));
  run.plan.speed_mm_s = FLAGS_speed_mm_s;
  run.plan.estimate_latency = FLAGS_estimate_latency;
  BEAMCAL_RETURN_IF_ERROR(PlannerTargetsFromFlags(&run.plan));
  if (run.minimal && FLAGS_sigma_edge == 0.0)
    return Status::InvalidInput(
        "--plan=minimal plans for the declared --sigma-edge: give one above 0");
  return run;
}

Status PlannerTargetsFromFlags(FixedBeamPlanOptions* plan) {
  // The fixed-beam target is the p95 of |dt| (issue 15: 0.05 mm).
  if (FlagGiven("target_mm")) {
    BEAMCAL_RETURN_IF_ERROR(InRange("--target-mm", FLAGS_target_mm, 1e-4, 10.0, "mm"));
    plan->target_mm = FLAGS_target_mm;
  }
  if (FLAGS_sensor_rot_sigma_deg != 0.0)
    BEAMCAL_RETURN_IF_ERROR(
        InRange("--sensor-rot-sigma-deg", FLAGS_sensor_rot_sigma_deg, 1e-4, 10.0, "deg (or 0)"));
  if (FLAGS_sensor_p_sigma_mm != 0.0)
    BEAMCAL_RETURN_IF_ERROR(
        InRange("--sensor-p-sigma-mm", FLAGS_sensor_p_sigma_mm, 1e-4, 10.0, "mm (or 0)"));
  plan->sensor_rotation_sigma_deg = FLAGS_sensor_rot_sigma_deg;
  plan->sensor_position_sigma_mm = FLAGS_sensor_p_sigma_mm;
  return Status::Ok();
}

Scenario FixedBeamScenario(const FixedBeamRun& run, std::mt19937_64* rng) {
  return FLAGS_scenario == "random" ? RandomForkScenario(run.fork, rng) : ForkScenario(run.fork);
}

int RunSimulateFixedBeam() {
  if (FLAGS_out.empty())
    return Fail(Status::InvalidInput("simulate needs --out=FILE for the session"));
  StatusOr<FixedBeamRun> run = FixedBeamRunFromFlags();
  if (!run.ok()) return Fail(run.status());
  const Status out = CheckOut(FLAGS_out);
  if (!out.ok()) return Fail(out);
  std::mt19937_64 rng(FLAGS_seed);
  const Scenario scenario = FixedBeamScenario(*run, &rng);
  StatusOr<std::unique_ptr<FixedBeamCell>> cell = FixedBeamCell::Create(scenario, run->cell, &rng);
  if (!cell.ok()) return Fail(cell.status());
  StatusOr<Session> session = Session();
  std::string what = "the search pattern";
  if (run->minimal) {
    // The planner starts from the simulated cell's values, as a real cell's
    // nominal ones, and estimates the rest.
    session = scenario.SessionSkeleton();
    session->observations.clear();
    DeclarePathNoise(run->cell, &*session);  // RunSearchPattern's does too.
    const StatusOr<FixedBeamPlanRun> plan =
        RunFixedBeamPlan(run->plan, scenario, cell->get(), &*session);
    if (!plan.ok()) return Fail(plan.status());
    what = "the minimal plan (target p95 " + Fixed(run->plan.target_mm, 3) + " mm, predicted " +
           (std::isfinite(plan->predicted_p95_mm) ? Fixed(plan->predicted_p95_mm, 4) + " mm"
                                                  : std::string("not determined")) +
           (plan->reached ? "" : ", target not reached") + ", " + "estimated " +
           std::to_string(plan->rounds.size()) + " times)";
  } else {
    session = RunSearchPattern(run->pattern, cell->get());
  }
  if (!session.ok()) return Fail(session.status());
  const StatusOr<std::string> text = SessionToJson(*session);
  if (!text.ok()) return Fail(text.status());
  const Status written = WriteOut(FLAGS_out, *text);
  if (!written.ok()) return Fail(written);
  int edges = 0;
  for (const Observation& o : session->observations) edges += static_cast<int>(o.edges.size());
  (IsStdout(FLAGS_out) ? std::cerr : std::cout)
      << "simulated a fixed-beam unit (" << scenario.name << ", " << FLAGS_fork_beams
      << " beams, seed " << FLAGS_seed << ") with " << what << " at " << Fixed(FLAGS_speed_mm_s, 0)
      << " mm/s: " << session->observations.size() << " passes, " << edges << " edges, cycle time "
      << Fixed((*cell)->ElapsedSeconds(), 1) << " s\n"
      << (IsStdout(FLAGS_out) ? std::string("wrote it to standard output") : "wrote " + FLAGS_out)
      << "\n";
  return 0;
}

}  // namespace beamcal::cli
