// beamcal sim-driver --scenario=paper|random --seed=N [--sigma-edge=MM] [--listen=127.0.0.1:PORT]
//     [--fail-after=K] [--fault=KIND --fault-at=K] [--capabilities=locate,scan] [--header=FILE]
//     [--tool-shift=DX,DY,DZ [--tool=NAME]] [--sensor-shift=DX,DY,DZ]
// beamcal sim-driver --device=fixed-beam [--fork-beams=2 --fork-angle-deg=90 --fork-gap-mm=0
//     --latency-ms --jitter-ms --path-mm --beam-width] ... (the same --listen, faults, --header)
//
// The simulated cell behind the driver protocol, so that `beamcal run` can be
// tried and tested without a robot: the cell of `simulate` for the same
// scenario, seed and noise, served on stdin/stdout or on one TCP connection
// on loopback, with the crash of --tool-shift / --sensor-shift applied (the
// cell a check finds changed). --header writes the cell's session header (what LOG.json
// starts as) and exits. --device=fixed-beam serves the fork unit of
// `simulate --device=fixed-beam` (capability pass), its robot at the start
// with the TCP at the fork's centre, where a user jogs it before a run.
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <iostream>
#include <random>
#include <thread>

#include "cli/check_flags.h"
#include "cli/commands.h"
#include "cli/fixed_beam_flags.h"
#include "cli/flags.h"
#include "cli/output.h"
#include "core/file_util.h"
#include "core/session_io.h"
#include "driver/cell_server.h"
#include "gflags/gflags.h"
#include "locate/locate.h"
#include "sim/fixed_beam_cell.h"
#include "sim/scenario.h"
#include "sim/simulated_cell.h"

DEFINE_string(listen, "",
              "Serve one TCP connection on 127.0.0.1:PORT (loopback only; port 0 picks one and "
              "prints it on stderr) instead of stdin/stdout.");
DEFINE_int32(fail_after, -1, "Exit (status 3) after answering this many requests (< 0: never).");
DEFINE_string(
    fault, "none",
    "Spoil one answer: exit | close | hang | garbage | not-object | no-ok | ok-not-bool | "
    "refuse | overflow | huge-number | quaternion | tcp-outside | missing-field | wrong-type | "
    "bad-beam | axes-outside | wrong-count | reached-off | off-path | unknown-tool | "
    "no-capability | huge-line (docs/DRIVER.md).");
DEFINE_int32(fault_at, 1,
             "The --fault spoils the first answer, from this request on (1-based), that it "
             "applies to.");
DEFINE_string(capabilities, "locate,scan",
              "What the driver offers: locate, scan, or both (comma-separated).");
DEFINE_string(header, "", "Write the cell's session header to FILE ('-': stdout) and exit.");

namespace beamcal::cli {
namespace {

void PrintPort(int port) {
  std::cerr << "sim-driver: listening on 127.0.0.1:" << port << std::endl;
}

Status ParseCapabilities(const std::string& spec, CellServerOptions* options) {
  options->offer_locate = options->offer_scan = false;
  size_t begin = 0;
  while (begin <= spec.size()) {
    const size_t comma = std::min(spec.find(',', begin), spec.size());
    const std::string c = spec.substr(begin, comma - begin);
    if (c == "locate")
      options->offer_locate = true;
    else if (c == "scan")
      options->offer_scan = true;
    else
      return Status::InvalidInput("--capabilities: \"" + c + "\" is not locate or scan");
    begin = comma + 1;
  }
  return Status::Ok();
}

// Keeps the process alive without answering, until it is killed or its
// input ends (a closed output: the client sees end of stream).
void WaitForInputToEnd() {
  char buffer[4096];
  for (;;) {
    const ssize_t n = ::read(STDIN_FILENO, buffer, sizeof(buffer));
    if (n == 0) return;
    if (n < 0 && errno != EINTR && errno != EAGAIN) return;
    if (n < 0) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

// stdin/stdout, or one connection on 127.0.0.1:port (port >= 0).
StatusOr<std::unique_ptr<LineChannel>> OpenChannel(int port) {
  // A client that is gone is an error to report, not a signal.
  ::signal(SIGPIPE, SIG_IGN);
  if (port >= 0) return AcceptOneOnLoopback(port, PrintPort);
  return std::unique_ptr<LineChannel>(std::make_unique<FdChannel>(
      STDIN_FILENO, STDOUT_FILENO, /*owned=*/false, "beamcal on stdin/stdout"));
}

// The program's end for the server's.
int Finish(StatusOr<ServeEnd> end, std::unique_ptr<LineChannel> channel) {
  if (!end.ok()) return Fail(end.status());
  switch (*end) {
    case ServeEnd::kBye:
      return 0;
    case ServeEnd::kExit:
      return 3;
    case ServeEnd::kClose:
      channel.reset();
      ::close(STDOUT_FILENO);
      WaitForInputToEnd();
      return 0;
    case ServeEnd::kHang:
      for (;;) std::this_thread::sleep_for(std::chrono::hours(1));
  }
  return 0;
}

// '-' is stdout, as every --out (WriteOut writes a file atomically too).
int WriteHeader(const Session& header) {
  const StatusOr<std::string> text = SessionToJson(header);
  const Status written = text.ok() ? WriteOut(FLAGS_header, *text) : text.status();
  return written.ok() ? 0 : Fail(written);
}

// The nominal tool offset a user would take from a drawing: the true one
// rounded to whole millimetres (off by up to 0.87 mm), so that a run is
// aimed as on a real cell, not with the answer.
Nominal DrawingNominal(const Scenario& scenario) {
  Nominal nominal;
  for (const ToolTruth& t : scenario.tools)
    nominal.tcp_in_flange.emplace_back(t.name, t.tcp_in_flange.array().round().matrix());
  return nominal;
}

// --device=fixed-beam: the fork unit behind `pass`.
int RunFixedBeamDriver(CellServerOptions server, int port) {
  if (FlagGiven("capabilities"))
    return Fail(Status::InvalidInput("--capabilities: a fixed-beam unit offers pass only"));
  StatusOr<FixedBeamRun> run = FixedBeamRunFromFlags();
  if (!run.ok()) return Fail(run.status());
  // The cell of `simulate --device=fixed-beam` for the same flags.
  std::mt19937_64 rng(FLAGS_seed);
  const Scenario scenario = FixedBeamScenario(*run, &rng);
  if (!FLAGS_header.empty()) {
    Session header = scenario.SessionSkeleton();
    header.nominal = DrawingNominal(scenario);
    DeclarePathNoise(run->cell, &header);
    return WriteHeader(header);
  }
  StatusOr<std::unique_ptr<FixedBeamCell>> cell = FixedBeamCell::Create(scenario, run->cell, &rng);
  if (!cell.ok()) return Fail(cell.status());
  const ToolTruth& tool = scenario.tools.front();
  server.mounted_tool = tool.name;
  // The user has jogged the TCP to the fork's centre, the tool hanging down.
  const Pose start = FlangePoseForTcp(scenario.base_from_sensor, tool.tcp_in_flange,
                                      ForkCentre(scenario.sensor), Eigen::Vector3d::UnitZ());
  StatusOr<std::unique_ptr<LineChannel>> channel = OpenChannel(port);
  if (!channel.ok()) return Fail(channel.status());
  StatusOr<ServeEnd> end =
      ServePassCell(cell->get(), scenario.sensor, start, channel->get(), server);
  return Finish(std::move(end), std::move(channel).value());
}

}  // namespace

int RunSimDriver() {
  if (FLAGS_device != "actuated" && FLAGS_device != "fixed-beam")
    return Fail(Status::InvalidInput("--device: \"" + FLAGS_device +
                                     "\" is not one of actuated, fixed-beam"));
  if (FLAGS_scenario != "paper" && FLAGS_scenario != "random")
    return Fail(
        Status::InvalidInput("--scenario: \"" + FLAGS_scenario + "\" is not one of paper, random"));
  if (!(FLAGS_sigma_edge >= 0.0) || !(FLAGS_sigma_edge <= 1.0))
    return Fail(Status::InvalidInput("--sigma-edge: " + std::to_string(FLAGS_sigma_edge) +
                                     " is not in [0, 1] mm"));
  CellServerOptions server;
  StatusOr<FaultKind> fault = ParseFaultKind(FLAGS_fault);
  if (!fault.ok()) return Fail(fault.status().WithPrefix("--fault"));
  server.fault = *fault;
  server.fault_at = FLAGS_fault_at;
  server.fail_after = FLAGS_fail_after;
  int port = -1;
  if (!FLAGS_listen.empty()) {
    const std::string prefix = "127.0.0.1:";
    char* end = nullptr;
    const long p = FLAGS_listen.rfind(prefix, 0) == 0
                       ? std::strtol(FLAGS_listen.c_str() + prefix.size(), &end, 10)
                       : -1;
    if (p < 0 || p > 65535 || end == nullptr || *end != '\0')
      return Fail(Status::InvalidInput("--listen: \"" + FLAGS_listen +
                                       "\" is not 127.0.0.1:PORT (loopback only)"));
    port = static_cast<int>(p);
  }
  if (FLAGS_device == "fixed-beam") return RunFixedBeamDriver(server, port);
  Status parsed = ParseCapabilities(FLAGS_capabilities, &server);
  if (!parsed.ok()) return Fail(parsed);

  // The cell of `simulate` for the same flags: the same generator draws the
  // random scenario, then all noise.
  std::mt19937_64 rng(FLAGS_seed);
  Scenario scenario = FLAGS_scenario == "paper" ? PaperScenario(FLAGS_sigma_edge)
                                                : RandomScenario(&rng, FLAGS_sigma_edge);
  // A crash since the calibration, for checks: of --tool, else the tool
  // mounted at the start (the scenario's first).
  const Status shifted =
      ApplyShiftFlags(FLAGS_tool.empty() ? scenario.tools.front().name : FLAGS_tool, &scenario);
  if (!shifted.ok()) return Fail(shifted);
  if (!FLAGS_header.empty()) {
    Session header = scenario.SessionSkeleton();
    SetLocateNoise(FLAGS_two_way, server.locate, &header);
    return WriteHeader(header);
  }
  StatusOr<std::unique_ptr<SimulatedCell>> cell =
      SimulatedCell::Create(scenario, SimulatedCellOptions(), &rng);
  if (!cell.ok()) return Fail(cell.status());
  server.mounted_tool = (*cell)->mounted_tool().name;
  StatusOr<std::unique_ptr<LineChannel>> channel = OpenChannel(port);
  if (!channel.ok()) return Fail(channel.status());
  StatusOr<ServeEnd> end = ServeCell(cell->get(), channel->get(), server);
  return Finish(std::move(end), std::move(channel).value());
}

}  // namespace beamcal::cli
