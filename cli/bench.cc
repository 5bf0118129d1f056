// beamcal bench --scenario=NAME[,NAME...] --trials=N --seed=S --out=DIR
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <set>
#include <sstream>

#include "bench/arc_sweep.h"
#include "bench/fixed_beam_trial.h"
#include "bench/monte_carlo.h"
#include "bench/report.h"
#include "bench/simulation.h"
#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/format_util.h"
#include "locate/locate.h"

namespace beamcal::cli {
namespace {

BenchScenario Scenario(const std::string& name, const std::string& cell, PlanKind plan,
                       double sigma_edge, const SimulatedCellOptions& cell_options, int trials) {
  BenchScenario s;
  s.name = name;
  s.sigma_edge = sigma_edge;
  s.trials = trials;
  s.source = [cell, plan, sigma_edge, cell_options](uint64_t seed) -> StatusOr<TrialSession> {
    SimulationOptions o;
    o.scenario = cell;
    o.seed = seed;
    o.sigma_edge = sigma_edge;
    o.procedure.plan = plan;
    o.cell = cell_options;
    return SimulateTrial(o);
  };
  return s;
}

// The cell of every scenario but two: an exact robot, no droplets.
SimulatedCellOptions ExactCell() { return SimulatedCellOptions(); }

// Droplets: a beam blocked 0.05 mm longer with probability `p` per scan.
SimulatedCellOptions DropletCell(double p) {
  SimulatedCellOptions c;
  c.spurious_probability = p;
  return c;
}

// The robot reaches each pose to the issue 17 cell's repeatability.
SimulatedCellOptions RobotNoiseCell() {
  SimulatedCellOptions c;
  c.robot_repeatability_mm = 0.02;
  c.robot_repeatability_deg = 0.005;
  return c;
}

// A fixed-beam unit's trials (random forks, the search pattern at 100 mm/s,
// 0.1 ms jitter): the classic method against the joint estimate, which with
// a latency estimates it. The classic estimate is kept where it misfits the
// declared noise (its own error, or the latency it does not model), so that
// both methods are compared on every session.
BenchScenario FixedBeamScenario(const std::string& name, double latency_ms, int trials) {
  FixedBeamTrialOptions options;
  options.latency_ms = latency_ms;
  BenchScenario s;
  s.name = name;
  s.sigma_edge = options.SigmaEdgeMm();
  s.trials = trials;
  s.methods = {Method::kClassic, Method::kJoint};
  s.estimate_latency = latency_ms > 0.0;
  s.keep_algebraic_misfits = true;
  s.source = [options](uint64_t seed) { return SimulateFixedBeamTrial(options, seed); };
  return s;
}

// The fixed-beam planner's trials on the same random forks (its adaptive run
// from nominal values off the truth, target p95 0.05 mm): the classic
// method and the joint estimate on the sessions it writes.
BenchScenario FixedBeamPlanScenario(const std::string& name, int trials) {
  FixedBeamTrialOptions options;
  BenchScenario s;
  s.name = name;
  s.sigma_edge = options.SigmaEdgeMm();
  s.trials = trials;
  s.methods = {Method::kClassic, Method::kJoint};
  s.keep_algebraic_misfits = true;
  s.source = [options](uint64_t seed) { return SimulateFixedBeamPlanTrial(options, seed); };
  return s;
}

// The names --scenario takes, in the order they run; "all" is every one.
// "noise" is the noise sweep (two scenarios of the paper's cell), "arc-sweep"
// the paper's Fig. 12 experiment (circle fits only, no sessions).
const std::vector<std::string> kBenchNames = {"paper",
                                              "noise",
                                              "arc-sweep",
                                              "random",
                                              "random-minimal",
                                              "spurious",
                                              "robot-noise",
                                              "fixed-beam",
                                              "fixed-beam-latency",
                                              "fixed-beam-minimal",
                                              "all"};

std::string JoinNames() {
  std::string names;
  for (const std::string& n : kBenchNames) names += (names.empty() ? "" : ", ") + n;
  return names;
}

// The comma-separated --scenario list as a set of names ("all" expanded).
StatusOr<std::set<std::string>> ParseScenarioList(const std::string& list) {
  std::set<std::string> chosen;
  std::stringstream in(list);
  for (std::string name; std::getline(in, name, ',');) {
    if (std::find(kBenchNames.begin(), kBenchNames.end(), name) == kBenchNames.end())
      return Status::InvalidInput("--scenario: \"" + name + "\" is not one of " + JoinNames() +
                                  " (or a comma-separated list of them)");
    if (name == "all")
      chosen.insert(kBenchNames.begin(), kBenchNames.end() - 1);  // Every name but "all".
    else
      chosen.insert(name);
  }
  if (chosen.empty()) return Status::InvalidInput("--scenario: empty; one of " + JoinNames());
  return chosen;
}

// The Monte Carlo scenarios among `chosen`, with `n` trials each; the noise
// sweep only draws a curve, so it needs fewer trials than the scenarios whose
// tails are reported.
std::vector<BenchScenario> Scenarios(const std::set<std::string>& chosen, int n) {
  const int sweep = std::min(n, 1000);
  std::vector<BenchScenario> scenarios;
  if (chosen.count("paper"))
    scenarios.push_back(
        Scenario("paper", "paper", PlanKind::kPaper, kPaperSigmaEdgeMm, ExactCell(), n));
  if (chosen.count("noise")) {
    scenarios.push_back(
        Scenario("noise-0.003", "paper", PlanKind::kPaper, 0.003, ExactCell(), sweep));
    scenarios.push_back(
        Scenario("noise-0.03", "paper", PlanKind::kPaper, 0.03, ExactCell(), sweep));
  }
  if (chosen.count("random"))
    scenarios.push_back(Scenario("random", "random", PlanKind::kPaper, 0.01, ExactCell(), n));
  if (chosen.count("random-minimal"))
    scenarios.push_back(
        Scenario("random-minimal", "random", PlanKind::kMinimal, 0.01, ExactCell(), n));
  if (chosen.count("spurious"))
    scenarios.push_back(
        Scenario("spurious", "paper", PlanKind::kPaper, 0.01, DropletCell(0.05), n));
  if (chosen.count("robot-noise"))
    scenarios.push_back(
        Scenario("robot-noise", "paper", PlanKind::kPaper, kPaperSigmaEdgeMm, RobotNoiseCell(), n));
  if (chosen.count("fixed-beam")) scenarios.push_back(FixedBeamScenario("fixed-beam", 0.0, n));
  if (chosen.count("fixed-beam-latency"))
    scenarios.push_back(FixedBeamScenario("fixed-beam-latency", 3.0, n));
  if (chosen.count("fixed-beam-minimal"))
    scenarios.push_back(FixedBeamPlanScenario("fixed-beam-minimal", n));
  return scenarios;
}

}  // namespace

int RunBench() {
  if (FLAGS_out.empty()) return Fail(Status::InvalidInput("bench needs --out=DIR"));
  if (FLAGS_out == "-")
    return Fail(Status::InvalidInput("--out=-: bench writes a folder of files, not one stream"));
  if (FLAGS_trials < 1 || FLAGS_trials > 10000000)
    return Fail(Status::InvalidInput("--trials: 1 to 10000000"));
  if (FLAGS_threads < 0) return Fail(Status::InvalidInput("--threads: 0 (all cores) or more"));
  const StatusOr<std::set<std::string>> chosen = ParseScenarioList(FLAGS_scenario);
  if (!chosen.ok()) return Fail(chosen.status());
  std::error_code ec;
  if (std::filesystem::exists(FLAGS_out, ec) && !std::filesystem::is_directory(FLAGS_out, ec))
    return Fail(Status::InvalidInput("--out=" + FLAGS_out + " is a file; bench writes a folder"));

  const int n = FLAGS_trials;
  const std::vector<BenchScenario> scenarios = Scenarios(*chosen, n);
  BenchOptions options;
  options.trials = n;
  options.seed = FLAGS_seed;
  options.threads = FLAGS_threads;
  const auto start = std::chrono::steady_clock::now();
  int last_percent = -1;
  options.progress = [&](int done, int total) {
    const int percent = static_cast<int>(100.0 * done / total);
    if (percent == last_percent && done != total) return;
    last_percent = percent;
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::cerr << "\rbench: " << done << "/" << total << " trials (" << percent << "%), "
              << Fixed(s, 1) << " s" << (done == total ? "\n" : "") << std::flush;
  };
  if (const Status checked = options.Check(); !checked.ok()) return Fail(checked);
  const BenchResult result = RunBench(scenarios, options);

  std::vector<ArcSweepRow> arc;
  if (chosen->count("arc-sweep")) {
    ArcSweepOptions a;
    a.trials = std::max(n, 1000);
    a.seed = FLAGS_seed;
    a.threads = FLAGS_threads;
    // The planar sigma of a located TCP at sigma_edge 0.01 mm.
    a.sigma_mm = PredictedTcpSigma(PaperScenario().sensor, kPaperSigmaEdgeMm, false).x();
    if (const Status checked = a.Check(); !checked.ok()) return Fail(checked);
    arc = RunArcSweep(a);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::string markdown = MarkdownReport(result, scenarios, arc, n);
  markdown +=
      "\nWall time " + Fixed(seconds, 1) + " s (seed " + std::to_string(FLAGS_seed) + ").\n";
  std::filesystem::create_directories(FLAGS_out, ec);
  if (ec)
    return Fail(
        Status::Failed("--out=" + FLAGS_out + ": cannot create the folder: " + ec.message()));
  const Status written =
      WriteBenchOutputs(result, scenarios, arc, markdown, FLAGS_out, FLAGS_plots);
  std::cout << markdown;
  if (!written.ok()) return Fail(written);
  std::cerr << "bench: wrote " << FLAGS_out << "/summary.csv, trials.csv, report.md"
            << (FLAGS_plots ? " and plots" : "") << "\n";
  return 0;
}

}  // namespace beamcal::cli
