#include "cli/provenance.h"

#include <filesystem>

#include "cli/version.h"
#include "core/sha256.h"
#include "core/utc.h"

namespace beamcal::cli {
namespace {

std::string& StoredCommandLine() {
  static std::string text = "beamcal";
  return text;
}

// An argument quoted for a POSIX shell where it needs it.
std::string ShellQuoted(const std::string& arg) {
  const bool plain = !arg.empty() && arg.find_first_not_of(
                                         "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                         "0123456789_-+=.,/:@%") == std::string::npos;
  if (plain) return arg;
  std::string quoted = "'";
  for (char c : arg) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

}  // namespace

void SetCommandLine(int argc, char** argv) {
  // The program as "beamcal", wherever it was started from.
  std::string text = "beamcal";
  for (int i = 1; i < argc; ++i) text += " " + ShellQuoted(argv[i]);
  StoredCommandLine() = text;
}

const std::string& CommandLineText() { return StoredCommandLine(); }

StatusOr<Provenance> MakeProvenance(const std::string& session_path) {
  Provenance p;
  p.beamcal = Version();
  p.session_file = std::filesystem::path(session_path).filename().string();
  StatusOr<std::string> digest = Sha256OfFile(session_path);
  if (!digest.ok()) return digest.status();
  p.session_sha256 = *digest;
  p.created_utc = UtcNow();
  p.command = CommandLineText();
  return p;
}

}  // namespace beamcal::cli
