// Where a result comes from (FORMAT.md, Additions: provenance), filled in for
// every result the program writes.
#ifndef BEAMCAL_CLI_PROVENANCE_H_
#define BEAMCAL_CLI_PROVENANCE_H_

#include <string>

#include "core/session.h"
#include "core/status.h"

namespace beamcal::cli {

// Records the command line (main() calls it once, before any command runs).
void SetCommandLine(int argc, char** argv);
// The command line as a shell would take it back: "beamcal estimate --session='my file.json'".
const std::string& CommandLineText();

// The provenance of a result estimated from the session file at
// `session_path`: this program's version, the file's base name and the
// SHA-256 of its bytes, the time now (UTC) and the command line. Failed when
// the file cannot be read.
StatusOr<Provenance> MakeProvenance(const std::string& session_path);

}  // namespace beamcal::cli

#endif  // BEAMCAL_CLI_PROVENANCE_H_
