// The beamcal program: `beamcal COMMAND --flag=value ...` (FORMAT.md).
#include <cstdio>
#include <cstring>
#include <iostream>
#include <string>

#include "cli/command_line.h"
#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/output.h"
#include "cli/provenance.h"
#include "cli/version.h"
#include "glog/logging.h"

namespace beamcal::cli {

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {"demo",
       "Simulates the paper's scenario with the paper's sequence, estimates it with every method "
       "and prints truth, estimates, errors, robot moves and cycle time side by side. "
       "--device=fixed-beam: a fixed fork of two beams, the standard search pattern at "
       "--speed-mm-s with --latency-ms (not declared in the session), --sigma-edge the latch "
       "noise along the path; the classic method, joint, and joint estimating the latency.",
       {"device", "seed", "sigma_edge", "speed_mm_s", "latency_ms"},
       RunDemo},
      {"validate",
       "Reads and checks one session file (unknown keys are warnings; likely convention "
       "mistakes such as lengths in metres, quaternions written x, y, z, w or rpy in radians "
       "are exit 2); prints what it holds, the motions it contains and which unknowns they "
       "determine.",
       {"session"},
       RunValidate},
      {"estimate",
       "Estimates the sensor pose and the tool offsets of one session, a folder of sessions or a "
       "comma-separated list; writes the result file(s) to --out (a folder for several sessions, "
       "'-' for stdout with one session) only on success.",
       {"session", "method", "loss", "out", "allow_partial", "estimate_radius", "estimate_latency",
        "estimate_robot_noise", "threads"},
       RunEstimate,
       {{"session",
         "Session file, a folder of *.json sessions, or a comma-separated list of either."},
        {"out",
         "Result file ('-' for standard output) for one session; a folder for several (each "
         "result named after its session; a name ending in .json is refused). Written "
         "atomically, never over anything but a regular file, only on success."}}},
      {"simulate",
       "Runs the adaptive procedure with a plan on the simulated cell and writes the session "
       "(--sigma-edge=0: noise-free). --device=fixed-beam: the search pattern of a fixed-beam "
       "unit (--scenario=paper a set fork cell, random a random one; --fork-*, --speed-mm-s, "
       "--latency-ms, --jitter-ms, --path-mm, --beam-width; --sigma-edge is the noise the session "
       "declares), or with --plan=minimal the fixed-beam planner: the fewest passes that reach "
       "a tool error p95 of --target-mm (default 0.05 there), replanned at each estimate, "
       "--estimate-latency to plan for the latency too, --sensor-rot-sigma-deg and "
       "--sensor-p-sigma-mm for the sensor frame's 1-sigma too.",
       {"device",
        "scenario",
        "plan",
        "seed",
        "sigma_edge",
        "target_mm",
        "two_way",
        "spurious",
        "latency_ms",
        "beam_width",
        "robot_mm",
        "robot_deg",
        "calibration",
        "tool",
        "tool_shift",
        "sensor_shift",
        "alpha",
        "speed_mm_s",
        "jitter_ms",
        "path_mm",
        "fork_beams",
        "fork_angle_deg",
        "fork_gap_mm",
        "estimate_latency",
        "sensor_rot_sigma_deg",
        "sensor_p_sigma_mm",
        "out"},
       RunSimulate,
       {{"out",
         "Session file to write, '-' for standard output (the summary then goes to "
         "standard error)."}}},
      {"plan",
       "Writes the motion plan (robot poses, sensor operations, predicted precision) as JSON: the "
       "nominal run of the adaptive procedure, its precision predicted for --sigma-edge (and the "
       "robot's --robot-mm, --robot-deg); --plan=check: the check plan against --calibration, its "
       "power predicted with the robot's noise too.",
       {"scenario", "plan", "seed", "sigma_edge", "target_mm", "two_way", "robot_mm", "robot_deg",
        "calibration", "tool", "alpha", "out"},
       RunPlan,
       {{"out",
         "Plan file to write, '-' for standard output (the summary then goes to "
         "standard error)."}}},
      {"bench",
       "Monte Carlo comparison of the methods on simulated sessions: prints a Markdown table, "
       "writes "
       "DIR/summary.csv, DIR/trials.csv, DIR/report.md and PNG plots.",
       {"scenario", "trials", "seed", "threads", "plots", "out"},
       RunBench,
       {{"scenario",
         "Comma-separated list: paper (the paper's cell and plan), noise (the paper's cell at "
         "sigma_edge 0.003 and 0.03 mm, at most 1000 trials), arc-sweep (the paper's Fig. 12: "
         "circle fits of one arc per radius, at least 1000 trials), random, random-minimal (random "
         "cells, the paper's and the minimal plan), spurious (droplets), robot-noise (the paper's "
         "cell and plan with a robot of 0.02 mm and 0.005 deg repeatability, declared in the "
         "sessions), fixed-beam and fixed-beam-latency (random fixed-beam forks with the search "
         "pattern at 100 mm/s and 0.1 ms jitter, without and with 3 ms latency: the classic "
         "method against the joint estimate, which estimates the latency), fixed-beam-minimal "
         "(the same forks with the fixed-beam planner's passes); all: every one."},
        {"out", "Output folder (created)."}}},
      {"export",
       "Writes a result's tool offset as the controller's tool data and the sensor frame H_S^B "
       "as its user/base frame, in the controller's syntax (kuka, abb, fanuc, yaskawa, ur) or "
       "every form as numbers (json); to --out or stdout.",
       {"result", "to", "tool", "slot", "out"},
       RunExport,
       {{"out", "Output file, '-' or absent for standard output."}}},
      {"check",
       "Checks the mounted tool(s) against a stored calibration from a short session: the "
       "shift of each tool (and of the sensor, where the flange orientations tell them apart) "
       "with its chi-square test, the verdict against --tolerance-mm and advice; the session's "
       "robot pose noise (robot), where declared, is part of each locate's noise, and residuals "
       "too large for the noise are a warning; writes the report (exit 0 ok, 5 out of "
       "tolerance or sensor moved) and with --update the calibration with the new offsets.",
       {"calibration", "session", "tolerance_mm", "alpha", "out", "update"},
       RunCheck},
      {"history",
       "Reads one cell's calibrations and check reports from --reports=DIR in time order; prints "
       "a table and a drift test per tool (a trend over the checks since the last calibration, "
       "significant at --alpha, with the days until it leaves the tolerance); with --out=DIR "
       "writes history.csv and a control chart per tool (history_TOOL.png).",
       {"reports", "tool", "alpha", "out"},
       RunHistory,
       {{"out", "Folder (it must exist) for history.csv and the control charts."}}},
      {"run",
       "Runs the adaptive procedure on a real cell through its driver (FORMAT.md, \"Running a "
       "cell\"); every locate is saved to --session before the next move, and the same command "
       "resumes. --plan=check runs the check plan against --calibration instead and then checks "
       "the log as `beamcal check` does (the report to --out; exit 0 ok, 5 out of tolerance or "
       "sensor moved; --update). A fixed-beam session (sensor without travel) runs the search "
       "pattern's passes at --speed-mm-s through a driver offering `pass`, aimed with the log's "
       "nominal.tools offset from where the driver's flange holds the TCP at the fork's centre; "
       "each pass is saved before the next (--estimate-latency: the unit's signal latency too); "
       "--plan=minimal runs the fixed-beam planner's passes instead, to a tool p95 of "
       "--target-mm (0.05 mm unless given) and, if given, the sensor's 1-sigma "
       "--sensor-rot-sigma-deg and --sensor-p-sigma-mm.",
       {"session", "driver", "plan", "target_mm", "sensor_rot_sigma_deg", "sensor_p_sigma_mm",
        "two_way", "method", "driver_timeout_s", "calibration", "tool", "tolerance_mm", "alpha",
        "update", "speed_mm_s", "estimate_latency", "out"},
       RunRun,
       {{"plan", "paper | minimal (calibrate), or check (check against --calibration)."},
        {"out", "The result file (paper, minimal) or the check report (check)."},
        {"tool", "Tool to check (default: the calibration's first)."}}},
      {"sim-driver",
       "Serves the simulated cell over the driver protocol on stdin/stdout or 127.0.0.1:PORT, with "
       "fault injection; --header writes the cell's session header. --device=fixed-beam serves "
       "the fork unit of `simulate --device=fixed-beam` (capability pass; --fork-*, "
       "--latency-ms, --jitter-ms, --path-mm, --beam-width), its TCP at the fork's centre at the "
       "start; its header gives nominal.tools, the true offsets rounded to mm.",
       {"device",       "scenario",       "seed",       "sigma_edge", "two_way", "listen",
        "capabilities", "fail_after",     "fault",      "fault_at",   "header",  "tool_shift",
        "sensor_shift", "tool",           "latency_ms", "jitter_ms",  "path_mm", "beam_width",
        "fork_beams",   "fork_angle_deg", "fork_gap_mm"},
       RunSimDriver,
       {{"tool", "Tool that --tool-shift moves (default: the one mounted at the start)."},
        {"device", "actuated (the paper's sensor) or fixed-beam (a fork unit, `pass` only)."}}},
  };
  return commands;
}

int Fail(const Status& status) {
  std::cerr << "beamcal: " << status.message() << "\n";
  return status.exit_code();
}

// What a command printed must have reached standard output: a write error
// there (closed, or full as /dev/full) is exit 1 where the command succeeded.
int FinishStdout(int exit_code) {
  const Status flushed = FlushStdout();
  if (!flushed.ok() && exit_code == 0) return Fail(flushed);
  return exit_code;
}

}  // namespace beamcal::cli

int main(int argc, char** argv) {
  using namespace beamcal::cli;
  google::InitGoogleLogging(argv[0]);
  FLAGS_logtostderr = true;
  FLAGS_minloglevel = google::GLOG_WARNING;

  SetCommandLine(argc, argv);
  if (argc < 2) {
    std::cerr << ProgramHelp();
    return 2;
  }
  if (!std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h") ||
      !std::strcmp(argv[1], "help")) {
    std::cout << ProgramHelp();
    return FinishStdout(0);
  }
  if (!std::strcmp(argv[1], "--version") || !std::strcmp(argv[1], "version")) {
    std::cout << "beamcal " << Version() << "\n";
    return FinishStdout(0);
  }
  const std::string name = argv[1];
  for (const Command& command : Commands()) {
    if (name != command.name) continue;
    bool help = false;
    const beamcal::Status status = ParseFlags(command, argc, argv, 2, &help);
    if (!status.ok()) return Fail(status);
    if (help) {
      std::cout << CommandHelp(command);
      return FinishStdout(0);
    }
    if (FLAGS_v > 0) FLAGS_minloglevel = google::GLOG_INFO;
    return FinishStdout(command.run());
  }
  std::cerr << "beamcal: unknown command \"" << name << "\"\n\n" << ProgramHelp();
  return 2;
}
