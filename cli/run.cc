// beamcal run --session=LOG.json --driver=exec:COMMAND|tcp:HOST:PORT --plan=... --out=RESULT.json
// beamcal run --plan=check --calibration=RESULT.json --tolerance-mm=0.2 --session=LOG.json
//             --driver=... --out=REPORT.json [--alpha=0.01] [--update=NEW_RESULT.json]
//
// The adaptive procedure, or the check plan against a stored calibration, on
// a real (or stand-in) cell through the driver protocol (FORMAT.md, "Running
// a cell"). LOG.json is the run log: its header describes the cell, and
// every completed locate is added to it atomically before the next move. The
// same command resumes a stopped run. At the end the log is estimated, or
// checked as `beamcal check` checks it. A fixed-beam session (a sensor
// without travel, with beams) runs the passes of the search pattern through
// the driver's `pass` request instead, each saved as it is done.
#include <signal.h>

#include <csignal>
#include <iostream>
#include <set>

#include "cli/check_flags.h"
#include "cli/commands.h"
#include "cli/fixed_beam_flags.h"
#include "cli/flags.h"
#include "cli/format_util.h"
#include "cli/output.h"
#include "cli/provenance.h"
#include "cli/summary.h"
#include "core/file_util.h"
#include "core/result_io.h"
#include "core/session_io.h"
#include "core/text.h"
#include "driver/driver_cell.h"
#include "estimator/estimate.h"
#include "locate/locate.h"
#include "motions/check_plan.h"
#include "motions/fixed_beam_plan.h"
#include "motions/fixed_beam_run.h"
#include "motions/procedure.h"
#include "sim/fixed_beam_cell.h"

DEFINE_string(driver, "",
              "The robot-and-sensor driver: exec:COMMAND (a child process through /bin/sh -c, "
              "JSON lines on its stdin/stdout) or tcp:HOST:PORT.");
DEFINE_double(driver_timeout_s, 120.0, "Longest wait for one answer of the driver, s.");

namespace beamcal::cli {
namespace {

// Where the run's progress (steps, the driver transcript, the summary)
// goes: stdout, unless the result itself goes there (--out=-).
std::ostream& Progress() { return IsStdout(FLAGS_out) ? std::cerr : std::cout; }

volatile std::sig_atomic_t g_stop_signal = 0;
void OnStopSignal(int signal) { g_stop_signal = signal; }

// SIGINT and SIGTERM only set a flag: the current request finishes, the log
// is saved, and the run stops before the next request. No SA_RESTART: a
// wait in poll() wakes, sees the flag is not its business, and goes on.
void InstallStopHandlers() {
  struct sigaction action {};
  action.sa_handler = OnStopSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

// A line for the terminal: long answers (edges) are cut.
std::string Shortened(const std::string& line) {
  constexpr size_t kShown = 240;
  return line.size() <= kShown
             ? line
             : line.substr(0, kShown) + " ... (" + std::to_string(line.size()) + " bytes)";
}

const char* StepName(ExecutedStep::Kind kind) {
  switch (kind) {
    case ExecutedStep::Kind::kMoveSensor:
      return "sensor move";
    case ExecutedStep::Kind::kMoveFlange:
      return "robot move";
    case ExecutedStep::Kind::kLocate:
      break;
  }
  return "locate";
}

// The run log: prints every step and writes the session after each new
// locate, before the procedure may command anything else.
class RunLog : public ProcedureObserver {
 public:
  RunLog(std::string path, bool check) : path_(std::move(path)), check_(check) {}

  Status OnStep(const ExecutedStep& step, const ProcedureResult& so_far) override {
    Progress() << "  " << StepName(step.kind) << " (" << step.stage << ")";
    if (step.kind == ExecutedStep::Kind::kLocate) {
      const Observation& o = so_far.session.observations.back();
      Progress() << " " << o.id << ": tcp_S " << Vec3(step.located_tcp, 4) << " mm"
                 << (step.replayed ? " (from " + path_ + ")" : "") << "; ";
      if (check_) {
        Progress() << Fixed((step.located_tcp - step.predicted_tcp).norm(), 4)
                   << " mm from where the calibration puts it";
      } else {
        Progress() << "predicted p95 |dt| now "
                   << (std::isfinite(step.predicted_tool_p95_mm)
                           ? Fixed(step.predicted_tool_p95_mm, 4) + " mm"
                           : std::string("not yet determined"));
      }
    }
    Progress() << std::endl;
    if (step.kind == ExecutedStep::Kind::kLocate && !step.replayed) {
      const Status saved = WriteSessionFile(so_far.session, path_);
      if (!saved.ok())
        return Status::Failed("cannot save the run log: " + saved.message() +
                              " (stopping before the next move)");
    }
    if (g_stop_signal != 0)
      return Status::Failed(std::string("stopped by ") + ::strsignal(g_stop_signal) + " after " +
                            std::to_string(so_far.session.observations.size()) +
                            " observations, all saved in " + path_);
    return Status::Ok();
  }

 private:
  std::string path_;
  bool check_;
};

// What runs: the procedure's plan and the estimate, or the check plan and
// the check.
struct RunSetup {
  ProcedureOptions options;
  EstimateOptions estimate;
  bool check = false;
  ToolCheckOptions check_options;
  CheckPlanOptions plan_options;
  CheckPlan plan;
  Session session;

  std::string PlanName() const { return check ? "check" : PlanKindName(options.plan); }
  // A sensor without travel, with beams: a fixed-beam unit, run with passes.
  bool FixedBeam() const { return !session.sensor.has_travel && session.sensor.NumBeams() > 0; }
  std::string Tool() const { return check ? plan.tool : session.tools.front().name; }
};

Status OptionsFromFlags(RunSetup* setup) {
  ProcedureOptions& options = setup->options;
  options.two_way = FLAGS_two_way;
  if (setup->check) {
    StatusOr<ToolCheckOptions> check = ToolCheckOptionsFromFlags();
    if (!check.ok()) return check.status();
    setup->check_options = *check;
    if (FLAGS_update == FLAGS_session)
      return Status::InvalidInput("--update would overwrite the run log " + FLAGS_session);
  } else {
    StatusOr<PlanKind> plan = ParsePlanKind(FLAGS_plan);
    if (!plan.ok())
      return Status::InvalidInput("--plan: \"" + FLAGS_plan +
                                  "\" is not one of paper, minimal, check");
    options.plan = *plan;
    if (!(FLAGS_target_mm > 0.0) || !std::isfinite(FLAGS_target_mm))
      return Status::InvalidInput("--target-mm: " + std::to_string(FLAGS_target_mm) +
                                  " is not a positive number of mm");
    options.target_mm = FLAGS_target_mm;
    StatusOr<Method> method = ParseMethod(FLAGS_method);
    if (!method.ok()) return Status::InvalidInput("--method: " + method.status().message());
    setup->estimate.method = *method;
    // A fixed-beam unit's signal latency, from the edges' velocities.
    setup->estimate.joint.estimate_latency = FLAGS_estimate_latency;
    if (FLAGS_estimate_latency && *method != Method::kJoint && *method != Method::kJointEdges)
      return Status::InvalidInput(
          "--estimate-latency needs --method=joint or joint-edges (the latency comes from the "
          "edges)");
  }
  return options.Check();
}

// The check plan against --calibration, for the noise of the log's sensor:
// the plan `plan --plan=check` writes for the same cell.
Status PlanTheCheck(RunSetup* setup) {
  StatusOr<CalibrationResult> calibration = ReadResultFile(FLAGS_calibration);
  if (!calibration.ok()) return calibration.status();
  CheckPlanOptions& o = setup->plan_options;
  o.tool = FLAGS_tool;
  o.alpha = FLAGS_alpha;
  o.sigma_tcp = CheckPlanSigma(setup->session.sensor, FLAGS_two_way);
  o.robot = setup->session.robot;
  StatusOr<CheckPlan> plan = PlanCheck(*calibration, o);
  if (!plan.ok()) return plan.status().WithPrefix(FLAGS_calibration);
  setup->plan = *plan;
  for (const Tool& t : setup->session.tools)
    if (t.name == plan->tool) return Status::Ok();
  return Status::InvalidInput(FLAGS_session + ": tools: no \"" + plan->tool +
                              "\", the tool the check of " + FLAGS_calibration + " is of");
}

// A fixed-beam log and the flags for its plan, before any move. Its noise
// is sigma_edge, as the session gives it.
Status PrepareFixedBeam(PlanKind plan, const Session& session) {
  if (plan != PlanKind::kMinimal) {
    if (!session.sensor.sigma_edge)
      std::cerr << "beamcal: warning: " << FLAGS_session
                << " declares no sensor.sigma_edge: the estimate takes the noise from the "
                   "residuals and cannot check the fit against it\n";
    return Status::Ok();
  }
  const Tool& tool = session.tools.front();
  if (tool.offset)
    return Status::InvalidInput(
        FLAGS_session + ": tools." + tool.name +
        ".offset makes it a reference tool, held at that offset, and --plan=minimal plans the "
        "passes that estimate it: give its offset as nominal.tools." +
        tool.name + " instead, or run --plan=paper");
  if (!session.sensor.sigma_edge)
    return Status::InvalidInput(FLAGS_session +
                                ": sensor.sigma_edge: missing; --plan=minimal plans the passes "
                                "for the declared noise of a latched edge (mm along the path)");
  FixedBeamPlanOptions targets;
  return PlannerTargetsFromFlags(&targets);
}

// The checks before the driver starts: flags, --out, the log's header.
Status Prepare(RunSetup* setup) {
  if (FLAGS_session.empty()) return Status::InvalidInput("run needs --session=LOG.json");
  if (FLAGS_driver.empty())
    return Status::InvalidInput("run needs --driver=exec:COMMAND or --driver=tcp:HOST:PORT");
  if (FLAGS_out.empty())
    return Status::InvalidInput(std::string("run needs --out=") +
                                (setup->check ? "REPORT.json" : "RESULT.json"));
  if (!(FLAGS_driver_timeout_s > 0.0) || !(FLAGS_driver_timeout_s <= 1e6))
    return Status::InvalidInput("--driver-timeout-s: " + std::to_string(FLAGS_driver_timeout_s) +
                                " is not a number of seconds in (0, 1e6]");
  BEAMCAL_RETURN_IF_ERROR(OptionsFromFlags(setup));
  BEAMCAL_RETURN_IF_ERROR(CheckOutputFile(FLAGS_out).WithPrefix("--out"));
  if (FLAGS_out == FLAGS_session)
    return Status::InvalidInput("--out would overwrite the run log " + FLAGS_session);
  StatusOr<Session> read = ReadSessionFile(FLAGS_session);
  if (!read.ok()) return read.status();
  setup->session = std::move(read).value();
  if (setup->FixedBeam()) {
    if (setup->check)
      return Status::InvalidInput(FLAGS_session +
                                  ": a fixed-beam unit (a sensor without travel) has no check plan "
                                  "yet: --plan=paper or minimal");
    BEAMCAL_RETURN_IF_ERROR(CheckPassSpeed());
    return PrepareFixedBeam(setup->options.plan, setup->session);
  }
  BEAMCAL_RETURN_IF_ERROR(RefuseGiven({"speed_mm_s", "sensor_rot_sigma_deg", "sensor_p_sigma_mm"},
                                      "is for a fixed-beam unit (a sensor without travel)"));
  SensorSpec& sensor = setup->session.sensor;
  if (!sensor.sigma_tcp && !sensor.sigma_tcp_xyz) {
    if (sensor.sigma_edge) {
      // The noise of a TCP located by beamcal's routine from sigma_edge.
      SetLocateNoise(setup->options.two_way, setup->options.locate, &setup->session);
    } else {
      std::cerr << "beamcal: " << FLAGS_session
                << ": sensor: no sigma_tcp or sigma_edge; the planner assumes 0.01 mm per "
                   "located TCP coordinate, as the estimators do\n";
    }
  }
  return setup->check ? PlanTheCheck(setup) : Status::Ok();
}

// The driver said hello, with the run's tool mounted.
StatusOr<std::unique_ptr<DriverCell>> ConnectCell(const RunSetup& setup) {
  StatusOr<std::unique_ptr<LineChannel>> channel =
      OpenDriverChannel(FLAGS_driver, FLAGS_driver_timeout_s);
  if (!channel.ok()) return channel.status();
  DriverCellOptions cell_options;
  cell_options.timeout_s = FLAGS_driver_timeout_s;
  cell_options.transcript = [](int request, bool sent, const std::string& line) {
    Progress() << (sent ? "-> " : "<- ") << request << " " << Shortened(line) << std::endl;
  };
  cell_options.stop_requested = [] { return g_stop_signal != 0; };
  StatusOr<std::unique_ptr<DriverCell>> cell =
      DriverCell::Connect(std::move(channel).value(), setup.session, cell_options);
  if (!cell.ok()) return Status::Failed(cell.status().message());
  const protocol::Hello& hello = (*cell)->hello();
  if (setup.FixedBeam() && !hello.pass)
    return Status::Failed(
        "request 1 (hello): the driver does not offer \"pass\": " + FLAGS_session +
        " is a fixed-beam unit (a sensor without travel), run with passes");
  if (!setup.FixedBeam() && !hello.locate && !hello.scan)
    return Status::Failed("request 1 (hello): the driver offers neither \"locate\" nor \"scan\": " +
                          FLAGS_session + " is an actuated sensor, located by either");
  if ((*cell)->hello().tool != setup.Tool()) {
    const Status mounted = (*cell)->MountTool(setup.Tool());
    if (!mounted.ok()) return mounted;
  }
  return cell;
}

// The calibration's end: the log estimated, the result written.
int EstimateAndWrite(const RunSetup& setup, const Session& session) {
  StatusOr<CalibrationResult> result = Estimate(session, setup.estimate);
  if (!result.ok()) return Fail(result.status().WithPrefix(FLAGS_session));
  // Every result says where it came from: here the log as the run left it.
  StatusOr<Provenance> provenance = MakeProvenance(FLAGS_session);
  if (!provenance.ok()) return Fail(provenance.status());
  result->provenance = *provenance;
  if (IsStdout(FLAGS_out)) {
    // The result alone on stdout; the summary with the progress.
    StatusOr<std::string> text = ResultToJson(*result);
    const Status written = text.ok() ? WriteOut(FLAGS_out, *text) : text.status();
    if (!written.ok()) return Fail(written);
    Progress() << ResultSummary(FLAGS_session, *result);
    return 0;
  }
  const Status written = WriteResultFile(*result, FLAGS_out);
  if (!written.ok()) return Fail(written);
  Progress() << ResultSummary(FLAGS_session, *result) << "wrote " << FLAGS_out << "\n";
  return 0;
}

// --- Fixed-beam units -------------------------------------------------------

// The standard search pattern's passes, laid out at the nominal cell.
StatusOr<std::vector<PlannedPass>> StandardPasses(const SensorSpec& sensor,
                                                  const Pose& base_from_sensor,
                                                  const Eigen::Vector3d& tcp_in_flange) {
  SearchPattern pattern;
  pattern.speeds_mm_s = {FLAGS_speed_mm_s};
  return SearchPatternPasses(pattern, sensor, base_from_sensor, tcp_in_flange);
}

// The planner's options from the flags: the fixed-beam target is the p95 of
// |dt| (issue 15), 0.05 mm unless --target-mm says otherwise.
FixedBeamPlanOptions PlannerOptions() {
  FixedBeamPlanOptions options;
  options.speed_mm_s = FLAGS_speed_mm_s;
  options.estimate_latency = FLAGS_estimate_latency;
  // Checked in PrepareFixedBeam.
  static_cast<void>(PlannerTargetsFromFlags(&options));
  return options;
}

// The tool offset the passes are aimed with: nominal.tools.NAME, else the
// offset of a reference tool.
StatusOr<Eigen::Vector3d> NominalTool(const Session& session, const Tool& tool) {
  if (session.nominal && session.nominal->Tool(tool.name)) return *session.nominal->Tool(tool.name);
  if (tool.offset) return *tool.offset;
  return Status::InvalidInput(
      FLAGS_session + ": nominal.tools." + tool.name +
      ": missing; a fixed-beam run aims its passes with the tool's nominal offset (mm in {F}, "
      "from its drawing; it is estimated all the same), or tools." +
      tool.name + ".offset for a reference tool of known offset");
}

// The sensor's nominal pose: the log's (laid out at the first start), else
// {S} axes along {B}'s with the fork's centre where the driver's flange puts
// the tool's nominal TCP (the user jogged it there).
StatusOr<Pose> NominalSensor(const Session& session, const Pose& hello_flange,
                             const Eigen::Vector3d& tcp_in_flange) {
  if (session.nominal && session.nominal->base_from_sensor)
    return *session.nominal->base_from_sensor;
  if (!session.observations.empty())
    return Status::InvalidInput(FLAGS_session + ": nominal.sensor: missing, with " +
                                std::to_string(session.observations.size()) +
                                " observations logged: the passes they came from cannot be laid "
                                "out again (a log of another run?)");
  Pose pose;
  pose.translation = hello_flange * tcp_in_flange - ForkCentre(session.sensor);
  return pose;
}

// The logged observations are passes of this plan: "p<k>", k in range, of
// the run's tool. The ids logged.
StatusOr<std::set<std::string>> LoggedPasses(const Session& session, const std::string& tool,
                                             size_t passes) {
  std::set<std::string> ids;
  for (size_t i = 0; i < session.observations.size(); ++i) {
    const Observation& o = session.observations[i];
    const std::string where =
        FLAGS_session + ": observations[" + std::to_string(i) + "] (id \"" + o.id + "\"): ";
    const std::optional<int> index = PassIndex(o.id);
    const size_t k = index ? static_cast<size_t>(*index) : passes;
    if (k >= passes)
      return Status::InvalidInput(where + "not one of the plan's " + std::to_string(passes) +
                                  " passes p0 to p" + std::to_string(passes - 1) +
                                  " (a log of another plan?)");
    if (o.tool != tool)
      return Status::InvalidInput(where + "tool: \"" + o.tool + "\", not the run's \"" + tool +
                                  "\"");
    ids.insert(o.id);
  }
  return ids;
}

// Prints a pass and saves the log when it grew, before the next request.
Status AfterPass(const std::string& id, size_t logged_before, const Session& so_far) {
  const bool met = so_far.observations.size() > logged_before;
  Progress() << "  pass " << id << ": "
             << (met ? std::to_string(so_far.observations.back().edges.size()) + " edges"
                     : std::string("no beam met"))
             << std::endl;
  if (met) {
    const Status saved = WriteSessionFile(so_far, FLAGS_session);
    if (!saved.ok())
      return Status::Failed("cannot save the run log: " + saved.message() +
                            " (stopping before the next pass)");
  }
  if (g_stop_signal != 0)
    return Status::Failed(std::string("stopped by ") + ::strsignal(g_stop_signal) + " after " +
                          std::to_string(so_far.observations.size()) +
                          " observations, all saved in " + FLAGS_session);
  return Status::Ok();
}

// The cell as the run knows it: the session's sensor at the nominal pose,
// its first tool at the nominal offset.
Scenario NominalCell(const Session& session, const Pose& sensor, const Eigen::Vector3d& tcp) {
  Scenario nominal;
  nominal.name = "nominal";
  nominal.sensor = session.sensor;
  nominal.base_from_sensor = sensor;
  const Tool& tool = session.tools.front();
  nominal.tools = {ToolTruth{tool.name, tool.radius, tcp, tool.offset.has_value()}};
  return nominal;
}

// The logged passes are the laid-out ones: each logged p<k> of a pass k of
// `passes` has its flange orientation, its direction and its speed. A log
// resumed with another --plan, --speed-mm-s or --estimate-latency would
// otherwise count as run passes that never were.
Status CheckLoggedLayout(const std::vector<PlannedPass>& passes, const Session& session) {
  for (size_t i = 0; i < session.observations.size(); ++i) {
    const Observation& o = session.observations[i];
    const std::optional<int> k = PassIndex(o.id);
    if (!k || *k >= static_cast<int>(passes.size()) || o.edges.empty()) continue;
    const PlannedPass& pass = passes[*k];
    const Edge& e = o.edges.front();
    const Eigen::Vector3d direction = (pass.to.translation - pass.from.translation).normalized();
    const Eigen::Vector3d v = e.flange_velocity.value_or(Eigen::Vector3d::Zero());
    if (e.base_from_flange &&
        RotationErrorDeg(e.base_from_flange->rotation, pass.from.rotation) <=
            protocol::kPassTurnToleranceDeg &&
        v.dot(direction) >= std::cos(protocol::kPassVelocityAngleDeg * kDegToRad) * v.norm() &&
        v.norm() <= protocol::kPassSpeedRange[1] * pass.speed_mm_s &&
        v.norm() >= protocol::kPassSpeedRange[0] * pass.speed_mm_s)
      continue;
    return Status::InvalidInput(
        FLAGS_session + ": observations[" + std::to_string(i) + "] (id \"" + o.id +
        "\"): not the pass " + o.id +
        " of this plan (its flange orientation, direction or speed differ): resume a run with "
        "the --plan, --speed-mm-s and --estimate-latency it was started with");
  }
  return Status::Ok();
}

// The planner's adaptive run from the nominal cell (motions/fixed_beam_run.h),
// each pass saved as it is done; a resumed run keeps the logged passes.
Status RunPlannedPasses(const Scenario& nominal, DriverCell* cell, Session* session) {
  size_t before = session->observations.size();
  const auto after_pass = [&](const Session& so_far) {
    const std::string id = so_far.observations.size() > before ? so_far.observations.back().id
                                                               : std::string("(planned)");
    const Status s = AfterPass(id, before, so_far);
    before = so_far.observations.size();
    return s;
  };
  const StatusOr<FixedBeamPlanRun> plan =
      RunFixedBeamPlan(PlannerOptions(), nominal, cell, session, after_pass);
  if (!plan.ok()) return plan.status();
  Progress() << "the plan " << (plan->reached ? "reached" : "did not reach")
             << " its target: predicted tool p95 "
             << (std::isfinite(plan->predicted_p95_mm) ? Fixed(plan->predicted_p95_mm, 4) + " mm"
                                                       : std::string("not determined"))
             << " after " << plan->rounds.size() << " estimates" << std::endl;
  return Status::Ok();
}

// Runs the plan's passes not yet in the log, each saved as it is done.
Status RunFixedBeamPasses(const std::vector<PlannedPass>& passes, const std::string& tool,
                          const std::set<std::string>& logged, DriverCell* cell, Session* session) {
  for (size_t k = 0; k < passes.size(); ++k) {
    const std::string id = "p" + std::to_string(k);
    if (logged.count(id)) continue;
    const size_t before = session->observations.size();
    BEAMCAL_RETURN_IF_ERROR(
        RunPasses({passes[k]}, tool, cell, session, static_cast<int>(k),
                  [&](const Session& so_far) { return AfterPass(id, before, so_far); }));
  }
  return Status::Ok();
}

// The beams no pass went through (blocked and cleared on one pass): the
// passes are aimed across the nominal fork, and a fork turned about z from
// it by more than about 30 deg (90 deg fork, simulated) meets some pass
// directions too obliquely for the pass's span.
std::string UncrossedBeams(const Session& session) {
  std::vector<bool> crossed(session.sensor.NumBeams(), false);
  for (const Observation& o : session.observations)
    for (const Edge& a : o.edges)
      for (const Edge& b : o.edges)
        if (a.beam == b.beam && a.blocked && !b.blocked) crossed[a.beam] = true;
  std::string missing;
  for (size_t k = 0; k < crossed.size(); ++k)
    if (!crossed[k]) missing += (missing.empty() ? "" : ", ") + std::to_string(k);
  return missing;
}

// A fixed-beam run: the nominal cell (saved at the first start), the plan's
// passes, those not logged run and saved, then the estimate.
int RunFixedBeam(RunSetup* setup) {
  Session& session = setup->session;
  const Tool& tool = session.tools.front();
  StatusOr<Eigen::Vector3d> tcp = NominalTool(session, tool);
  if (!tcp.ok()) return Fail(tcp.status());
  const bool first_start = !(session.nominal && session.nominal->base_from_sensor);
  if (first_start && !session.observations.empty())
    return Fail(NominalSensor(session, Pose(), *tcp).status());
  InstallStopHandlers();
  StatusOr<std::unique_ptr<DriverCell>> cell = ConnectCell(*setup);
  if (!cell.ok()) return Fail(cell.status());
  StatusOr<Pose> sensor = NominalSensor(session, (*cell)->hello().flange, *tcp);
  if (!sensor.ok()) return Fail(sensor.status());
  const bool planned = setup->options.plan == PlanKind::kMinimal;
  const Scenario nominal = NominalCell(session, *sensor, *tcp);
  // The standard pattern's passes, or the planner's seed (the passes after
  // it are planned as the run goes).
  StatusOr<std::vector<PlannedPass>> passes = planned
                                                  ? FixedBeamSeedPasses(PlannerOptions(), nominal)
                                                  : StandardPasses(session.sensor, *sensor, *tcp);
  if (!passes.ok()) return Fail(passes.status());
  const size_t most = planned ? static_cast<size_t>(PlannerOptions().max_passes) : passes->size();
  StatusOr<std::set<std::string>> logged = LoggedPasses(session, tool.name, most);
  if (!logged.ok()) return Fail(logged.status());
  const Status layout = CheckLoggedLayout(*passes, session);
  if (!layout.ok()) return Fail(layout);
  if (first_start) {
    // Before the first pass, so that a resumed run lays out the same passes.
    if (!session.nominal) session.nominal = Nominal();
    session.nominal->base_from_sensor = *sensor;
    const Status saved = WriteSessionFile(session, FLAGS_session);
    if (!saved.ok()) return Fail(Status::Failed("cannot save the run log: " + saved.message()));
  }
  Progress() << (planned ? std::to_string(passes->size()) + " seed passes and those planned"
                         : std::to_string(passes->size()) + " passes")
             << ", " << logged->size() << " in " << FLAGS_session << std::endl;
  const Status run = planned
                         ? RunPlannedPasses(nominal, cell->get(), &session)
                         : RunFixedBeamPasses(*passes, tool.name, *logged, cell->get(), &session);
  const std::string last = (*cell)->last_request();
  cell->reset();  // Bye, and the driver process reaped.
  if (!run.ok()) {
    // A driver fault or a stop is kFailed; the planner's estimate failing
    // is any other code, and the same data would fail the same way.
    if (run.code() == StatusCode::kFailed)
      std::cerr << "beamcal: the " << setup->PlanName() << " plan stopped after "
                << session.observations.size() << " observations (" << FLAGS_session
                << " holds every completed pass; the same command resumes)"
                << (run.message().find(last) == std::string::npos ? " at " + last : "") << ": "
                << run.message() << "\n";
    else
      std::cerr << "beamcal: the " << setup->PlanName() << " plan's estimate after "
                << session.observations.size() << " observations failed (" << FLAGS_session
                << " holds every completed pass): " << run.message() << "\n";
    return run.exit_code();
  }
  Progress() << "done: " << session.observations.size() << " observations in " << FLAGS_session
             << std::endl;
  const std::string uncrossed = UncrossedBeams(session);
  if (!uncrossed.empty())
    std::cerr << "beamcal: warning: no pass went through beam(s) " << uncrossed
              << " (blocked and cleared on one pass): the passes are aimed across the fork of "
              << FLAGS_session
              << "'s nominal.sensor; a fork turned about z by more than about 30 deg from it is "
                 "met too obliquely: give its orientation in nominal.sensor of a fresh log\n";
  return EstimateAndWrite(*setup, session);
}

}  // namespace

int RunRun() {
  RunSetup setup;
  setup.check = FLAGS_plan == "check";
  const Status prepared = Prepare(&setup);
  if (!prepared.ok()) return Fail(prepared);
  const size_t logged = setup.session.observations.size();
  if (setup.check) Progress() << CheckPlanSummary(setup.plan, setup.plan_options);
  Progress() << (logged == 0 ? "starting" : "resuming") << " the " << setup.PlanName()
             << " plan on " << FLAGS_driver << " (" << FLAGS_session << ": " << logged
             << " observations)" << std::endl;
  if (setup.FixedBeam()) return RunFixedBeam(&setup);

  InstallStopHandlers();
  StatusOr<std::unique_ptr<DriverCell>> cell = ConnectCell(setup);
  if (!cell.ok()) return Fail(cell.status());
  RunLog log(FLAGS_session, setup.check);
  const ProcedureResult run =
      setup.check ? RunCheckPlan(setup.plan, cell->get(), setup.session, setup.options, &log)
                  : RunProcedure(cell->get(), setup.session, setup.options, &log);
  // Where it stopped, for a stop the driver's messages do not name.
  const std::string last = (*cell)->last_request();
  cell->reset();  // Bye, and the driver process reaped.
  if (!run.status.ok()) {
    std::cerr << "beamcal: the " << setup.PlanName() << " plan stopped after "
              << run.session.observations.size() << " observations (" << FLAGS_session
              << " holds every completed locate; the same command resumes)"
              << (run.status.message().find(last) == std::string::npos ? " at " + last : "") << ": "
              << run.status.message() << "\n";
    return run.status.exit_code();
  }
  Progress() << "done: " << run.robot_poses << " robot poses, " << run.session.observations.size()
             << " observations in " << FLAGS_session;
  if (setup.check) {
    Progress() << std::endl;
    // What `beamcal check` does, on the log as the run left it.
    return CheckAndReport(setup.check_options);
  }
  Progress() << "; predicted p95 tool error " << Fixed(run.predicted_tool_p95_mm, 4) << " mm"
             << std::endl;
  return EstimateAndWrite(setup, run.session);
}

}  // namespace beamcal::cli
