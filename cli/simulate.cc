// beamcal simulate ... --out=FILE   and   beamcal plan ... --out=FILE
#include <cmath>
#include <iostream>

#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/format_util.h"
#include "cli/output.h"
#include "cli/simulation_flags.h"
#include "core/session_io.h"
#include "core/text.h"
#include "estimator/covariance.h"
#include "motions/plan_io.h"
#include "motions/planning_model.h"

namespace beamcal::cli {

StatusOr<SimulationOptions> SimulationOptionsFromFlags() {
  SimulationOptions o;
  if (FLAGS_scenario != "paper" && FLAGS_scenario != "random")
    return Status::InvalidInput("--scenario: \"" + FLAGS_scenario +
                                "\" is not one of paper, random");
  o.scenario = FLAGS_scenario;
  StatusOr<PlanKind> plan = ParsePlanKind(FLAGS_plan);
  if (!plan.ok()) return Status::InvalidInput("--plan: " + plan.status().message());
  o.procedure.plan = *plan;
  o.seed = FLAGS_seed;
  if (!(FLAGS_sigma_edge >= 0.0) || !(FLAGS_sigma_edge <= 1.0))
    return Status::InvalidInput("--sigma-edge: " + std::to_string(FLAGS_sigma_edge) +
                                " is not in [0, 1] mm");
  o.sigma_edge = FLAGS_sigma_edge;
  if (!(FLAGS_target_mm > 0.0) || !std::isfinite(FLAGS_target_mm))
    return Status::InvalidInput("--target-mm: " + std::to_string(FLAGS_target_mm) +
                                " is not a positive number of mm");
  o.procedure.target_mm = FLAGS_target_mm;
  o.procedure.two_way = FLAGS_two_way;
  if (!(FLAGS_spurious >= 0.0 && FLAGS_spurious <= 1.0))
    return Status::InvalidInput("--spurious: a probability in [0, 1]");
  o.cell.spurious_probability = FLAGS_spurious;
  if (!(FLAGS_latency_ms >= 0.0 && FLAGS_latency_ms <= 1000.0))
    return Status::InvalidInput("--latency-ms: in [0, 1000]");
  o.cell.latency_s = FLAGS_latency_ms / 1000.0;
  if (!(FLAGS_beam_width >= 0.0 && FLAGS_beam_width <= 10.0))
    return Status::InvalidInput("--beam-width: in [0, 10] mm");
  o.beam_width = FLAGS_beam_width;
  // What a session may declare (the reader's limits, core/session.h).
  StatusOr<RobotNoise> robot = RobotNoiseFromFlags();
  if (!robot.ok()) return robot.status();
  o.cell.robot_repeatability_mm = robot->sigma_p;
  o.cell.robot_repeatability_deg = robot->sigma_rot_deg;
  BEAMCAL_RETURN_IF_ERROR(o.Check());
  return o;
}

// The options from the flags and a checked --out file, before any work.
StatusOr<SimulationOptions> OptionsWritingTo(const std::string& command, const std::string& what) {
  if (FLAGS_out.empty()) return Status::InvalidInput(command + " needs --out=FILE for the " + what);
  StatusOr<SimulationOptions> options = SimulationOptionsFromFlags();
  if (!options.ok()) return options;
  const Status out = CheckOut(FLAGS_out);
  if (!out.ok()) return out;
  return options;
}

// The summary goes where the file does not: standard error when the file
// goes to standard output.
std::ostream& SummaryStream() { return IsStdout(FLAGS_out) ? std::cerr : std::cout; }

std::string Wrote() {
  return IsStdout(FLAGS_out) ? std::string("wrote it to standard output") : "wrote " + FLAGS_out;
}

int RunSimulate() {
  if (FLAGS_device == "fixed-beam") return RunSimulateFixedBeam();
  if (FLAGS_device != "actuated")
    return Fail(Status::InvalidInput("--device: \"" + FLAGS_device +
                                     "\" is not one of actuated, fixed-beam"));
  const Status fixed_beam_only =
      RefuseGiven({"speed_mm_s", "jitter_ms", "path_mm", "fork_beams", "fork_angle_deg",
                   "fork_gap_mm", "sensor_rot_sigma_deg", "sensor_p_sigma_mm"},
                  "is for --device=fixed-beam");
  if (!fixed_beam_only.ok()) return Fail(fixed_beam_only);
  if (FLAGS_plan == "check") return RunSimulateCheck();
  StatusOr<SimulationOptions> options = OptionsWritingTo("simulate", "session");
  if (!options.ok()) return Fail(options.status());
  StatusOr<SimulationRun> run = Simulate(*options);
  if (!run.ok()) return Fail(run.status());
  const ProcedureResult& p = run->procedure;
  if (!p.status.ok()) {
    // The procedure stopped: the session so far is valid but incomplete, so
    // nothing is written to --out.
    return Fail(Status::Failed(std::string("the ") + PlanKindName(options->procedure.plan) +
                               " plan stopped after " + std::to_string(p.locates) +
                               " locates: " + p.status.message()));
  }
  const StatusOr<std::string> text = SessionToJson(run->trial.session);
  if (!text.ok()) return Fail(text.status());
  const Status written = WriteOut(FLAGS_out, *text);
  if (!written.ok()) return Fail(written);
  SummaryStream() << "simulated the " << options->scenario << " scenario with the "
                  << PlanKindName(options->procedure.plan) << " plan (seed " << options->seed
                  << ", sigma_edge " << Fixed(options->sigma_edge, 4) << " mm): " << p.robot_poses
                  << " robot poses, " << p.locates << " locates, cycle time "
                  << Fixed(p.cycle_time_s, 1) << " s; predicted p95 tool error "
                  << Fixed(p.predicted_tool_p95_mm, 4) << " mm\n"
                  << Wrote() << " (" << run->trial.session.observations.size()
                  << " observations)\n";
  return 0;
}

int RunPlan() {
  if (FLAGS_plan == "check") return RunPlanCheck();
  StatusOr<SimulationOptions> options = OptionsWritingTo("plan", "plan");
  if (!options.ok()) return Fail(options.status());
  if (options->sigma_edge == 0.0)
    return Fail(
        Status::InvalidInput("--sigma-edge: the predicted precision needs a noise level above 0"));
  // The nominal run: the poses the adaptive procedure commands when every
  // locate is exact; its precision predicted for sigma_edge.
  options->noise_free = true;
  StatusOr<SimulationRun> run = Simulate(*options);
  if (!run.ok()) return Fail(run.status());
  const ProcedureResult& p = run->procedure;
  PlanFile plan;
  plan.scenario = options->scenario;
  plan.sigma_edge = options->sigma_edge;
  plan.options = options->procedure;
  plan.run = &p;
  const Session& session = run->trial.session;
  // The session carries the plan's noise levels (sigma_edge > 0, checked above).
  const StatusOr<CramerRaoBound> bound =
      ComputeCramerRaoBound(session, TruthOf(session), ProblemOptions::WithNoiseOf(session));
  // A bound that failed or leaves directions undetermined predicts nothing.
  std::string why_not;
  if (!bound.ok()) {
    why_not = bound.status().message();
  } else if (!bound->observability.complete()) {
    why_not = "the run leaves unknowns undetermined";
  } else {
    plan.labels = bound->labels;
    plan.covariance = bound->covariance;
    plan.tool_p95_mm = NormQuantile95(bound->ToolCovariance(session.tools.front().name));
  }
  StatusOr<std::string> text = PlanToJson(plan);
  if (!text.ok()) return Fail(text.status());
  const Status written = WriteOut(FLAGS_out, *text);
  if (!written.ok()) return Fail(written);
  SummaryStream() << PlanKindName(options->procedure.plan) << " plan for the " << options->scenario
                  << " scenario: " << p.robot_poses << " robot poses, " << p.locates
                  << " locates, cycle time " << Fixed(p.cycle_time_s, 1)
                  << " s; predicted p95 tool error "
                  << (plan.tool_p95_mm ? Fixed(*plan.tool_p95_mm, 4) + " mm"
                                       : "not determined (" + why_not + ")")
                  << " at sigma_edge " << Fixed(options->sigma_edge, 4) << " mm"
                  << (p.status.ok() ? "" : " (stopped: " + p.status.message() + ")") << "\n"
                  << Wrote() << "\n";
  return p.status.ok() ? 0 : 1;
}

}  // namespace beamcal::cli
