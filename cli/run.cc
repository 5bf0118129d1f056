// beamcal run --session=LOG.json --driver=exec:COMMAND|tcp:HOST:PORT --plan=... --out=RESULT.json
// beamcal run --plan=check --calibration=RESULT.json --tolerance-mm=0.2 --session=LOG.json
//             --driver=... --out=REPORT.json [--alpha=0.01] [--update=NEW_RESULT.json]
//
// The adaptive procedure, or the check plan against a stored calibration, on
// a real (or stand-in) cell through the driver protocol (FORMAT.md, "Running
// a cell"). LOG.json is the run log: its header describes the cell, and
// every completed locate is added to it atomically before the next move. The
// same command resumes a stopped run. At the end the log is estimated, or
// checked as `beamcal check` checks it.
#include <signal.h>

#include <csignal>
#include <iostream>

#include "cli/check_flags.h"
#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/format_util.h"
#include "cli/output.h"
#include "cli/provenance.h"
#include "cli/summary.h"
#include "core/file_util.h"
#include "core/result_io.h"
#include "core/session_io.h"
#include "driver/driver_cell.h"
#include "estimator/estimate.h"
#include "locate/locate.h"
#include "motions/check_plan.h"
#include "motions/procedure.h"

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
  StatusOr<CheckPlan> plan = PlanCheck(*calibration, o);
  if (!plan.ok()) return plan.status().WithPrefix(FLAGS_calibration);
  setup->plan = *plan;
  for (const Tool& t : setup->session.tools)
    if (t.name == plan->tool) return Status::Ok();
  return Status::InvalidInput(FLAGS_session + ": tools: no \"" + plan->tool +
                              "\", the tool the check of " + FLAGS_calibration + " is of");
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
