// Writes the fuzzers' seed corpus (fuzz/corpus, docs/RELIABILITY.md,
// "Fuzzing"): sessions of every kind the simulator, the bench and the tests
// make, the results every method gives on them, the check reports of
// `beamcal check` on one of them, and the sim driver's answers.
//   make_fuzz_corpus OUT_DIR       writes OUT_DIR/session/*.json,
//                                  OUT_DIR/result/*.json,
//                                  OUT_DIR/check/*.json and
//                                  OUT_DIR/driver/*.jsonl
// Run by scripts/make_fuzz_corpus.sh. The hand-written sessions and the bad
// cases are tests/data/good and tests/data/bad, which scripts/fuzz.sh adds.
#include <signal.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <functional>
#include <iostream>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "bench/paper_sequence.h"
#include "bench/simulation.h"
#include "core/session_io.h"
#include "driver/cell_server.h"
#include "driver/driver_cell.h"
#include "estimator/check_report.h"
#include "estimator/estimate.h"
#include "fuzz/driver_conversation.h"
#include "locate/locate.h"
#include "motions/check_plan.h"
#include "motions/procedure.h"
#include "sim/scenario.h"
#include "sim/simulated_cell.h"
#include "sim/synthetic.h"

namespace beamcal {
namespace {

struct Named {
  std::string name;
  Session session;
};

// Every kind of run `beamcal simulate` and the bench make: both scenarios and
// plans, two-way scans, latency, spurious interruptions, a beam width, no noise.
std::vector<Named> SimulatedSessions() {
  struct Variant {
    const char* name;
    void (*apply)(SimulationOptions*);
  };
  const Variant variants[] = {
      {"default", [](SimulationOptions*) {}},
      {"two_way", [](SimulationOptions* o) { o->procedure.two_way = true; }},
      {"latency", [](SimulationOptions* o) { o->cell.latency_s = 0.005; }},
      {"spurious", [](SimulationOptions* o) { o->cell.spurious_probability = 0.2; }},
      {"beam_width", [](SimulationOptions* o) { o->beam_width = 0.2; }},
      {"noise_free", [](SimulationOptions* o) { o->noise_free = true; }},
  };
  std::vector<Named> out;
  for (const char* scenario : {"paper", "random"}) {
    for (PlanKind plan : {PlanKind::kPaper, PlanKind::kMinimal}) {
      for (const Variant& v : variants) {
        SimulationOptions o;
        o.scenario = scenario;
        o.seed = 3;
        o.procedure.plan = plan;
        v.apply(&o);
        StatusOr<SimulationRun> run = Simulate(o);
        if (!run.ok()) continue;
        out.push_back({std::string("sim_") + scenario + "_" + PlanKindName(plan) + "_" + v.name,
                       run->procedure.session});
      }
    }
  }
  return out;
}

// The sessions the estimator tests build from the measurement model.
std::vector<Named> SyntheticSessions() {
  std::vector<Named> out;
  std::mt19937_64 rng(5);
  const Scenario paper = PaperScenario();
  GeneralMotionOptions general;
  out.push_back({"general", MakeGeneralSession(paper, general, &rng)});
  general.sigma = Eigen::Vector3d::Zero();
  general.write_sigma = false;
  out.push_back({"general_exact_no_sigma", MakeGeneralSession(paper, general, &rng)});

  // Pivot: the TCP held at one sensor point (rotation undetermined).
  Session pivot = paper.SessionSkeleton();
  pivot.sensor.sigma_tcp = 0.01;
  const Eigen::Vector3d tcp = TrueTcpInSensor(paper, paper.start_base_from_flange);
  for (int j = 0; j < 8; ++j) {
    const Eigen::Quaterniond rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(0.05 * j, Eigen::Vector3d(1, j % 3, 1).normalized())) *
        paper.start_base_from_flange.rotation;
    pivot.observations.push_back(PointObservation(paper, FlangeForTcp(paper, rotation, tcp),
                                                  "pivot" + std::to_string(j),
                                                  Eigen::Vector3d::Constant(0.01), &rng));
  }
  out.push_back({"pivot", pivot});

  // Pure translations only (t and p_S inseparable).
  Session translations = paper.SessionSkeleton();
  for (int j = 0; j < 6; ++j) {
    const Pose flange(paper.start_base_from_flange.rotation,
                      paper.start_base_from_flange.translation +
                          Eigen::Vector3d(5.0 * (j % 3), 4.0 * (j % 2), 3.0 * j));
    translations.observations.push_back(PointObservation(paper, flange, "t" + std::to_string(j),
                                                         Eigen::Vector3d::Constant(0.01), &rng));
  }
  out.push_back({"translations_only", translations});

  // The paper's sequence: with a prior, with a reference tool, without either.
  PaperSequenceOptions sequence;
  sequence.sigma_tcp = 0.01;
  out.push_back({"paper_sequence_prior", PaperSequenceSession(paper, sequence, &rng)});
  sequence.sensor_height_prior = false;
  sequence.reference_tool = true;
  out.push_back({"paper_sequence_reference", PaperSequenceSession(paper, sequence, &rng)});
  sequence.reference_tool = false;
  sequence.stage_labels = false;
  out.push_back({"paper_sequence_no_height", PaperSequenceSession(paper, sequence, &rng)});
  sequence.reorient = false;
  out.push_back({"paper_sequence_no_reorient", PaperSequenceSession(paper, sequence, &rng)});

  // A random cell.
  std::mt19937_64 cell_rng(9);
  out.push_back({"general_random", MakeGeneralSession(RandomScenario(&cell_rng), general, &rng)});
  return out;
}

bool Write(const std::string& path, const StatusOr<std::string>& text) {
  if (!text.ok()) {
    std::cerr << path << ": " << text.status().message() << "\n";
    return false;
  }
  const Status written = WriteFileAtomically(path, *text);
  if (!written.ok()) std::cerr << written.message() << "\n";
  return written.ok();
}

// `beamcal check` of `calibration` (a result of `session`) on the
// calibration's check plan, its TCPs located where the calibration predicts
// them with the tool shifted by `shift_mm` (0.05 mm: changed, 0.5 mm: out of
// tolerance): the report with its verdict.
StatusOr<std::string> CheckReport(const CalibrationResult& calibration, const Session& session,
                                  const Eigen::Vector3d& shift_mm) {
  const ToolResult& tool = calibration.tools.front();
  StatusOr<CheckPlan> plan = PlanCheck(calibration, CheckPlanOptions());
  if (!plan.ok()) return plan.status();
  Session check = CheckPlanSession(calibration, session.sensor, tool.name, plan->targets);
  for (Observation& o : check.observations)
    o.tcp_in_sensor =
        calibration.base_from_sensor.Inverse() * (o.base_from_flange * (tool.offset + shift_mm));
  StatusOr<ToolCheckReport> report = CheckTools(calibration, check);
  if (!report.ok()) return report.status();
  CheckReportSource source;
  source.calibration_file = "calibration.json";
  source.session_file = "check.json";
  source.created_utc = "2026-12-16T12:00:00Z";
  return CheckReportToJson(*report, source);
}

// The sim driver's answers (driver/cell_server.h, as `beamcal sim-driver`
// gives them, with `fault` injected from request `fault_at` on) to a
// DriverCell that `talk`s to it, one line each: what `beamcal run` reads.
std::string DriverAnswers(const std::function<void(Cell*)>& talk, FaultKind fault, int fault_at) {
  const Scenario paper = PaperScenario();
  std::mt19937_64 rng(7);
  StatusOr<std::unique_ptr<SimulatedCell>> sim =
      SimulatedCell::Create(paper, SimulatedCellOptions(), &rng);
  int to_driver[2], to_beamcal[2];
  if (!sim.ok() || ::pipe(to_driver) != 0 || ::pipe(to_beamcal) != 0) return "";
  CellServerOptions server;
  server.mounted_tool = (*sim)->mounted_tool().name;
  server.fault = fault;
  server.fault_at = fault_at;
  FdChannel served(to_driver[0], to_beamcal[1], /*owned=*/true, "beamcal");
  std::thread driver([&] { ServeCell(sim->get(), &served, server).ok(); });
  std::string answers;
  DriverCellOptions options;
  options.transcript = [&](int, bool sent, const std::string& line) {
    if (!sent) answers += line + "\n";
  };
  {
    Session header = paper.SessionSkeleton();
    SetLocateNoise(false, LocateOptions(), &header);
    StatusOr<std::unique_ptr<DriverCell>> cell = DriverCell::Connect(
        std::make_unique<FdChannel>(to_beamcal[0], to_driver[1], /*owned=*/true, "sim driver"),
        header, options);
    if (cell.ok()) talk(cell->get());
  }  // Bye, or (after a fault) the connection closed: the server ends either way.
  driver.join();
  return answers;
}

// The fuzzer's conversation and a whole run of the paper plan, each as the
// sim driver answers it and with every fault it injects that leaves an
// answer to read (not an exit, a closed output, a hang or a 17 MB line), at
// the first request it applies to and from the sixth (a scan) on.
int WriteDriverAnswers(const std::string& dir) {
  ::signal(SIGPIPE, SIG_IGN);  // A fault ends the connection with answers unread.
  const Scenario paper = PaperScenario();
  const std::function<void(Cell*)> conversation = [&](Cell* cell) { Converse(paper, cell); };
  const std::function<void(Cell*)> run = [&](Cell* cell) {
    Session header = paper.SessionSkeleton();
    SetLocateNoise(false, LocateOptions(), &header);
    RunProcedure(cell, header, ProcedureOptions());
  };
  int files = Write(dir + "/run.jsonl", DriverAnswers(run, FaultKind::kNone, 1));
  files += Write(dir + "/conversation.jsonl", DriverAnswers(conversation, FaultKind::kNone, 1));
  std::set<std::string> written;
  for (const auto& [kind, name] : FaultKindNames()) {
    if (kind == FaultKind::kExit || kind == FaultKind::kClose || kind == FaultKind::kHang ||
        kind == FaultKind::kHugeLine)
      continue;
    for (int at : {1, 6}) {
      const std::string answers = DriverAnswers(conversation, kind, at);
      if (written.insert(answers).second)
        files += Write(dir + "/fault_" + name + "_" + std::to_string(at) + ".jsonl", answers);
    }
  }
  return files;
}

// Bad cases made from a good file: each key in `keys` renamed (so the
// member is missing and an unknown one present), a number made non-JSON or
// out of range, and the text cut in half.
int WriteBadVariants(const std::string& dir, const std::string& name, const std::string& text,
                     const std::vector<std::string>& keys) {
  int files = 0;
  auto variant = [&](const std::string& what, const std::string& from, const std::string& to) {
    const size_t at = text.find(from);
    if (at == std::string::npos) return;
    std::string bad = text;
    bad.replace(at, from.size(), to);
    files += Write(dir + "/bad_" + name + "_" + what + ".json", bad);
  };
  for (const std::string& key : keys) variant("no_" + key, "\"" + key + "\":", "\"" + key + "_\":");
  variant("nan", "[", "[NaN, ");
  variant("overflow", "[", "[1e999, ");
  variant("huge", "[", "[1e300, ");
  variant("string_for_array", "[", "\"x\", [");
  files += Write(dir + "/bad_" + name + "_truncated.json", text.substr(0, text.size() / 2));
  return files;
}

}  // namespace
}  // namespace beamcal

int main(int argc, char** argv) {
  using namespace beamcal;  // NOLINT
  if (argc != 2) {
    std::cerr << "usage: make_fuzz_corpus OUT_DIR\n";
    return 2;
  }
  const std::string dir = argv[1];
  std::filesystem::create_directories(dir + "/session");
  std::filesystem::create_directories(dir + "/result");
  std::filesystem::create_directories(dir + "/check");
  std::filesystem::create_directories(dir + "/driver");
  std::vector<Named> sessions = SimulatedSessions();
  for (Named& n : SyntheticSessions()) sessions.push_back(std::move(n));
  int files = 0;
  for (const Named& n : sessions) {
    files += Write(dir + "/session/" + n.name + ".json", SessionToJson(n.session));
    for (Method method : {Method::kJoint, Method::kJointEdges, Method::kClosedForm,
                          Method::kClosedFormHyper, Method::kLinear}) {
      EstimateOptions options;
      options.method = method;
      options.joint.allow_partial = true;
      const StatusOr<CalibrationResult> result = Estimate(n.session, options);
      if (!result.ok()) continue;
      files += Write(dir + "/result/" + n.name + "_" + MethodName(method) + ".json",
                     ResultToJson(*result));
    }
  }
  // Bad cases of the smallest simulated session and of its joint result.
  const std::string session_text = *SessionToJson(sessions.front().session);
  files += WriteBadVariants(dir + "/session", "session", session_text,
                            {"format", "version", "sensor", "tools", "observations", "flange",
                             "tcp_S", "beams_deg", "radius", "q_wxyz", "axes", "edges"});
  const StatusOr<CalibrationResult> joint = Estimate(sessions.front().session, EstimateOptions());
  if (joint.ok())
    files += WriteBadVariants(dir + "/result", "result", *ResultToJson(*joint),
                              {"format", "version", "method", "sensor", "sensor_sigma", "tools",
                               "offset", "sigma", "covariance", "order", "matrix", "residuals",
                               "count", "rms", "observability", "rank", "solver"});
  // Check reports of each verdict on the joint result, and bad cases.
  for (const auto& [name, shift] :
       {std::pair<const char*, Eigen::Vector3d>{"unchanged", Eigen::Vector3d::Zero()},
        {"changed", Eigen::Vector3d(0.05, 0.0, 0.0)},
        {"out_of_tolerance", Eigen::Vector3d(0.0, 0.3, 0.4)}}) {
    if (!joint.ok()) break;
    const StatusOr<std::string> report = CheckReport(*joint, sessions.front().session, shift);
    files += Write(dir + "/check/check_" + name + ".json", report);
    if (report.ok() && shift.isZero())
      files += WriteBadVariants(dir + "/check", "check", *report,
                                {"format", "version", "created_utc", "verdict", "tolerance_mm",
                                 "tools", "offset_now", "shift_sigma_mm"});
  }
  files += WriteDriverAnswers(dir + "/driver");
  std::cout << files << " files in " << dir << "\n";
  return 0;
}
