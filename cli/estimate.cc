// beamcal estimate --session=PATH --method=... --loss=... --out=PATH
#include "estimator/estimate.h"

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <iostream>
#include <map>
#include <thread>

#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/output.h"
#include "cli/provenance.h"
#include "cli/summary.h"
#include "core/file_util.h"
#include "core/result_io.h"
#include "core/session_io.h"
#include "estimator/conventions.h"

namespace beamcal::cli {
namespace {

namespace fs = std::filesystem;

// The session files of --session: a file, a folder (its *.json, sorted) or a
// comma-separated list of either. *several is true unless it was one file.
StatusOr<std::vector<std::string>> SessionPaths(const std::string& spec, bool* several) {
  std::vector<std::string> paths;
  std::vector<std::string> parts;
  size_t begin = 0;
  while (begin <= spec.size()) {
    const size_t comma = spec.find(',', begin);
    const std::string part =
        spec.substr(begin, comma == std::string::npos ? std::string::npos : comma - begin);
    if (!part.empty()) parts.push_back(part);
    if (comma == std::string::npos) break;
    begin = comma + 1;
  }
  *several = parts.size() > 1;
  for (const std::string& part : parts) {
    std::error_code ec;
    if (fs::is_directory(part, ec)) {
      *several = true;
      std::vector<std::string> found;
      for (const auto& entry : fs::directory_iterator(part, ec))
        if (entry.path().extension() == ".json" && entry.is_regular_file())
          found.push_back(entry.path().string());
      if (ec) return Status::InvalidInput(part + ": cannot list the folder: " + ec.message());
      if (found.empty()) return Status::InvalidInput(part + ": no *.json sessions in the folder");
      std::sort(found.begin(), found.end());
      paths.insert(paths.end(), found.begin(), found.end());
    } else {
      paths.push_back(part);  // A missing file is reported when it is read.
    }
  }
  if (paths.empty())
    return Status::InvalidInput("estimate needs --session=FILE, a folder or a list");
  return paths;
}

StatusOr<EstimateOptions> OptionsFromFlags() {
  EstimateOptions options;
  StatusOr<Method> method = ParseMethod(FLAGS_method);
  if (!method.ok()) return Status::InvalidInput("--method: " + method.status().message());
  options.method = *method;
  if (FLAGS_loss == "none")
    options.joint.loss = LossType::kNone;
  else if (FLAGS_loss == "huber")
    options.joint.loss = LossType::kHuber;
  else if (FLAGS_loss == "cauchy")
    options.joint.loss = LossType::kCauchy;
  else
    return Status::InvalidInput("--loss: \"" + FLAGS_loss + "\" is not one of none, huber, cauchy");
  options.joint.allow_partial = FLAGS_allow_partial;
  options.joint.estimate_radius = FLAGS_estimate_radius;
  options.joint.estimate_latency = FLAGS_estimate_latency;
  if (FLAGS_estimate_latency && options.method != Method::kJoint &&
      options.method != Method::kJointEdges)
    return Status::InvalidInput(
        "--estimate-latency needs --method=joint or joint-edges (the latency comes from the "
        "edges)");
  options.estimate_robot_noise = FLAGS_estimate_robot_noise;
  if (FLAGS_estimate_robot_noise && options.method != Method::kJoint &&
      options.method != Method::kJointEdges)
    return Status::InvalidInput(
        "--estimate-robot-noise needs --method=joint or joint-edges (the noise comes from the "
        "joint fit's residuals)");
  if (FLAGS_threads < 0) return Status::InvalidInput("--threads: 0 (all cores) or more");
  if (FLAGS_estimate_radius && options.method != Method::kJointEdges)
    return Status::InvalidInput(
        "--estimate-radius needs --method=joint-edges (radii come from the edges)");
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  return options;
}

// With several sessions --out is a folder: an existing one, or a name that
// does not look like a result file (it is created).
Status CheckOutputFolder(const std::string& out) {
  if (IsStdout(out))
    return Status::InvalidInput(
        "--out=-: standard output takes one result; with several sessions --out is a folder");
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec))
    return Status::InvalidInput("--out=" + out +
                                ": with several sessions --out is a folder, and this is a file");
  if (!fs::exists(out, ec) && fs::path(out).extension() == ".json")
    return Status::InvalidInput("--out=" + out +
                                ": with several sessions --out is a folder (each result is named "
                                "after its session), and this names a .json file");
  return Status::Ok();
}

struct Outcome {
  std::optional<CalibrationResult> result;
  Status status;
  std::vector<std::string> reader_warnings;  // Of the session file.
};

// One session file: read, checked for convention mistakes, estimated, its
// provenance and the reader's warnings in the result.
Outcome EstimateFile(const std::string& path, const EstimateOptions& options) {
  Outcome outcome;
  StatusOr<Session> session = ReadSessionFile(path);
  if (!session.ok()) {
    outcome.status = session.status();
    return outcome;
  }
  outcome.reader_warnings = session->warnings;
  outcome.status = CheckConventions(*session, path);
  if (!outcome.status.ok()) return outcome;
  StatusOr<CalibrationResult> result = Estimate(*session, options);
  if (!result.ok()) {
    outcome.status = result.status().WithPrefix(path);
    return outcome;
  }
  StatusOr<Provenance> provenance = MakeProvenance(path);
  if (!provenance.ok()) {
    outcome.status = provenance.status();
    return outcome;
  }
  result->provenance = *provenance;  // The estimator put the reader's warnings in the result.
  outcome.result = std::move(*result);
  return outcome;
}

}  // namespace

int RunEstimate() {
  StatusOr<EstimateOptions> options = OptionsFromFlags();
  if (!options.ok()) return Fail(options.status());
  bool several = false;
  StatusOr<std::vector<std::string>> paths = SessionPaths(FLAGS_session, &several);
  if (!paths.ok()) return Fail(paths.status());

  // Where results go, checked before any work: never over an input.
  std::vector<std::string> outputs(paths->size());
  if (!FLAGS_out.empty()) {
    if (several) {
      const Status folder = CheckOutputFolder(FLAGS_out);
      if (!folder.ok()) return Fail(folder);
      std::map<std::string, size_t> session_of_output;
      for (size_t i = 0; i < paths->size(); ++i) {
        outputs[i] = (fs::path(FLAGS_out) / fs::path((*paths)[i]).filename()).string();
        // Two sessions of one name (from different folders) would overwrite
        // each other's result.
        const auto [it, inserted] = session_of_output.emplace(outputs[i], i);
        if (!inserted)
          return Fail(Status::InvalidInput("--out=" + FLAGS_out + ": " + (*paths)[it->second] +
                                           " and " + (*paths)[i] + " would both be written to " +
                                           outputs[i]));
      }
    } else {
      outputs[0] = FLAGS_out;
      const Status out = CheckOut(FLAGS_out);
      if (!out.ok()) return Fail(out);
    }
    for (size_t i = 0; i < outputs.size(); ++i) {
      std::error_code ec;
      if (!IsStdout(outputs[i]) && fs::exists(outputs[i], ec) &&
          fs::equivalent(outputs[i], (*paths)[i], ec))
        return Fail(Status::InvalidInput("--out would overwrite the session " + (*paths)[i]));
    }
  }

  // Sessions are independent: estimate them on all cores.
  std::vector<Outcome> outcomes(paths->size());
  const int threads = std::max(
      1, std::min<int>(FLAGS_threads > 0 ? FLAGS_threads : std::thread::hardware_concurrency(),
                       static_cast<int>(paths->size())));
  std::atomic<size_t> next{0};
  auto work = [&]() {
    for (size_t i = next++; i < paths->size(); i = next++) {
      outcomes[i] = EstimateFile((*paths)[i], *options);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();

  int exit_code = 0;
  bool created_folder = false;
  std::ostream& summary_out = IsStdout(FLAGS_out) ? std::cerr : std::cout;
  for (size_t i = 0; i < outcomes.size(); ++i) {
    const Outcome& o = outcomes[i];
    if (!o.result) {
      // Without a result (whose summary lists them), the reader's warnings
      // may explain the failure.
      for (const std::string& w : o.reader_warnings) std::cerr << "beamcal: warning: " << w << "\n";
      const int code = Fail(o.status);
      if (exit_code == 0) exit_code = code;
      continue;
    }
    summary_out << ResultSummary((*paths)[i], *o.result);
    if (outputs[i].empty()) continue;
    if (IsStdout(outputs[i])) {
      StatusOr<std::string> text = ResultToJson(*o.result);
      const Status written = text.ok() ? WriteOut(outputs[i], *text) : text.status();
      if (!written.ok()) {
        const int code = Fail(written);
        if (exit_code == 0) exit_code = code;
      }
      continue;
    }
    if (several && !created_folder) {
      std::error_code ec;
      fs::create_directories(FLAGS_out, ec);
      if (ec)
        return Fail(
            Status::Failed("--out=" + FLAGS_out + ": cannot create the folder: " + ec.message()));
      created_folder = true;
    }
    const Status written = WriteResultFile(*o.result, outputs[i]);
    if (!written.ok()) {
      const int code = Fail(written);
      if (exit_code == 0) exit_code = code;
    }
  }
  return exit_code;
}

}  // namespace beamcal::cli
