// beamcal check --calibration=RESULT.json --session=CHECK.json --tolerance-mm=0.2
//                [--alpha=0.01] [--out=REPORT.json] [--update=NEW_RESULT.json]
#include <cmath>
#include <filesystem>
#include <iostream>

#include "cli/check_flags.h"
#include "cli/commands.h"
#include "cli/flags.h"
#include "cli/provenance.h"
#include "core/session_io.h"
#include "core/sha256.h"
#include "core/utc.h"
#include "estimator/check_report.h"
#include "estimator/tool_check.h"

namespace beamcal::cli {
namespace {

constexpr int kExitOutOfTolerance = 5;  // FORMAT.md, Additions: exit status 5.

struct InputFile {
  std::string path, bytes;
};

StatusOr<InputFile> Slurp(const std::string& path) {
  StatusOr<std::string> bytes = ReadFileToString(path, ReadOptions().max_file_bytes);
  if (!bytes.ok()) return bytes.status();
  return InputFile{path, std::move(*bytes)};
}

std::string BaseName(const std::string& path) {
  return std::filesystem::path(path).filename().string();
}

}  // namespace

StatusOr<ToolCheckOptions> ToolCheckOptionsFromFlags() {
  if (FLAGS_calibration.empty())
    return Status::InvalidInput("--calibration=RESULT.json is required");
  if (FLAGS_session.empty()) return Status::InvalidInput("--session=CHECK.json is required");
  if (!(FLAGS_tolerance_mm > 0.0) || !std::isfinite(FLAGS_tolerance_mm))
    return Status::InvalidInput("--tolerance-mm: a positive number of mm is required (e.g. 0.2)");
  if (FLAGS_tolerance_mm > 100.0)
    return Status::InvalidInput("--tolerance-mm=" + std::to_string(FLAGS_tolerance_mm) +
                                ": over 100 mm; the tolerance is in mm, not micrometres?");
  if (!(FLAGS_alpha > 0.0 && FLAGS_alpha < 0.5))
    return Status::InvalidInput("--alpha: a significance level in (0, 0.5), e.g. 0.01");
  for (const auto& [flag, path] :
       {std::pair<const char*, std::string>{"--out", FLAGS_out}, {"--update", FLAGS_update}}) {
    if (path.empty() || path == "-") continue;
    const Status writable = CheckOutputFile(path);
    if (!writable.ok()) return writable.WithPrefix(flag);
  }
  if (FLAGS_update == "-") return Status::InvalidInput("--update: a file, not stdout");
  ToolCheckOptions options;
  options.tolerance_mm = FLAGS_tolerance_mm;
  options.alpha = FLAGS_alpha;
  options.calibration_name = FLAGS_calibration;
  options.session_name = FLAGS_session;
  BEAMCAL_RETURN_IF_ERROR(options.Check());
  return options;
}

int RunCheck() {
  StatusOr<ToolCheckOptions> options = ToolCheckOptionsFromFlags();
  if (!options.ok()) return Fail(options.status());
  return CheckAndReport(*options);
}

int CheckAndReport(const ToolCheckOptions& options) {
  StatusOr<InputFile> calibration_file = Slurp(FLAGS_calibration);
  if (!calibration_file.ok()) return Fail(calibration_file.status());
  StatusOr<CalibrationResult> calibration = ParseResult(calibration_file->bytes, FLAGS_calibration);
  if (!calibration.ok()) return Fail(calibration.status());
  StatusOr<InputFile> session_file = Slurp(FLAGS_session);
  if (!session_file.ok()) return Fail(session_file.status());
  StatusOr<Session> session = ParseSession(session_file->bytes, FLAGS_session);
  if (!session.ok()) return Fail(session.status());

  StatusOr<ToolCheckReport> report = CheckTools(*calibration, *session, options);
  if (!report.ok()) return Fail(report.status());
  // The report holds them too; a misfit must not pass unseen on a terminal.
  for (const std::string& w : report->warnings) std::cerr << "beamcal: warning: " << w << "\n";

  CheckReportSource source;
  source.calibration_file = BaseName(FLAGS_calibration);
  source.calibration_sha256 = Sha256Hex(calibration_file->bytes);
  source.session_file = BaseName(FLAGS_session);
  source.session_sha256 = Sha256Hex(session_file->bytes);
  source.created_utc = UtcNow();
  StatusOr<std::string> text = CheckReportToJson(*report, source);
  if (!text.ok()) return Fail(text.status());

  if (!FLAGS_update.empty()) {
    CalibrationResult updated = report->updated;
    Provenance provenance;
    provenance.session_file = source.session_file;
    provenance.session_sha256 = source.session_sha256;
    provenance.created_utc = source.created_utc;
    provenance.command = CommandLineText();
    updated.provenance = provenance;
    const Status written = WriteResultFile(updated, FLAGS_update);
    if (!written.ok()) return Fail(written);
  }
  if (FLAGS_out.empty() || FLAGS_out == "-") {
    std::cout << *text << std::flush;
    if (!std::cout) return Fail(Status::Failed("cannot write to stdout"));
  } else {
    const Status written = WriteFileAtomically(FLAGS_out, *text);
    if (!written.ok()) return Fail(written);
    std::cout << report->verdict << ": " << report->advice << "\nwrote " << FLAGS_out
              << (FLAGS_update.empty() ? "" : " and " + FLAGS_update) << "\n";
  }
  return report->verdict == "ok" ? 0 : kExitOutOfTolerance;
}

}  // namespace beamcal::cli
