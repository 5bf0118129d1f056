// Reading and writing session and result files (FORMAT.md).
//
// The reader validates everything and reports the first problem as
// InvalidInput, naming the file, the observation (index and id) and the field:
//   s.json: observations[3] (id "arc0-03"): flange.q_wxyz: norm 0.906 is not 1
// Malformed JSON is reported with its line and column; a key given twice in
// one object is refused. Memory is bounded: observations are built and read
// one at a time from the text (see ReadOptions). Writers go through a
// temporary file and a rename, so a reader never sees a half-written file.
#ifndef BEAMCAL_CORE_SESSION_IO_H_
#define BEAMCAL_CORE_SESSION_IO_H_

#include <cstddef>
#include <cstdint>
#include <string>

#include "core/session.h"
#include "core/status.h"

namespace beamcal {

struct ReadOptions {
  // Files larger than this are refused before they are read (bounds memory).
  std::uintmax_t max_file_bytes = std::uintmax_t{1} << 30;
  // Deeper JSON nesting is refused (the format needs 5 levels).
  int max_depth = 32;
  // JSON held in memory at once: one observation, or the rest of the file.
  // The reader builds and reads the observations one at a time, so memory
  // is the session itself plus this much (a JSON value costs 10-20 times
  // its text).
  size_t max_json_bytes = size_t{16} << 20;
  // More tools are refused: a cell has a handful, and the estimate's cost
  // grows with the cube of the unknowns (3 per tool; 500 tools took 190 s).
  size_t max_tools = 64;
};

// `name` is the file name used in messages.
StatusOr<Session> ParseSession(const std::string& text, const std::string& name,
                               const ReadOptions& options = ReadOptions());
StatusOr<Session> ReadSessionFile(const std::string& path,
                                  const ReadOptions& options = ReadOptions());

// JSON text of a session. Fails (InvalidInput) on a non-finite number.
StatusOr<std::string> SessionToJson(const Session& session);
Status WriteSessionFile(const Session& session, const std::string& path);

StatusOr<CalibrationResult> ParseResult(const std::string& text, const std::string& name,
                                        const ReadOptions& options = ReadOptions());
StatusOr<CalibrationResult> ReadResultFile(const std::string& path,
                                           const ReadOptions& options = ReadOptions());
StatusOr<std::string> ResultToJson(const CalibrationResult& result);
Status WriteResultFile(const CalibrationResult& result, const std::string& path);

// Reads a whole regular file of at most max_bytes.
StatusOr<std::string> ReadFileToString(const std::string& path, std::uintmax_t max_bytes);
// Writes `content` to `path` through a temporary file in the same folder and
// a rename: either the old file or the complete new one exists, never a part.
Status WriteFileAtomically(const std::string& path, const std::string& content);
// Whether a file can be written at `path` (its folder exists, it is not a
// folder): InvalidInput naming what is wrong, so that a command can refuse a
// bad --out before it does any work.
Status CheckOutputFile(const std::string& path);

}  // namespace beamcal

#endif  // BEAMCAL_CORE_SESSION_IO_H_
