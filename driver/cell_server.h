// The driver side of the protocol: serves any Cell over a LineChannel, one
// answer per request (`beamcal sim-driver` serves the simulated cell with
// it). With capability `locate` it runs locate/'s routine on its side; with
// only `scan` beamcal runs it over axes/scan/beams requests. ServePassCell
// serves a fixed-beam unit (capability `pass`).
//
// Fault injection, for tests of beamcal against a driver that misbehaves:
// after `fail_after` answers the server ends (the program exits), and a
// Fault spoils the answer of one request (the first from request `at` on to
// which its kind applies).
#ifndef BEAMCAL_DRIVER_CELL_SERVER_H_
#define BEAMCAL_DRIVER_CELL_SERVER_H_

#include <string>
#include <vector>

#include "core/cell.h"
#include "core/status.h"
#include "driver/line_channel.h"
#include "locate/locate.h"

namespace beamcal {

enum class FaultKind {
  kNone,
  kExit,          // Exit instead of answering.
  kClose,         // Close the output instead of answering, and keep running.
  kHang,          // Never answer.
  kGarbage,       // A line that is not JSON.
  kNotObject,     // A JSON array.
  kNoOk,          // No "ok".
  kOkNotBool,     // "ok": "yes".
  kRefuse,        // ok: false, error "fault".
  kOverflow,      // A number of the answer's main field is 1e999 (no double).
  kHugeNumber,    // A number of the answer's main field is 1e300.
  kQuaternion,    // A flange quaternion of norm 1.1 (hello, move).
  kTcpOutside,    // tcp_S 500 mm beside the crossing (locate).
  kMissingField,  // The main field left out (flange, axes, tcp_S, edges, blocked).
  // For pass answers (with edges): overflow, huge-number and quaternion spoil
  // the first edge's flange; bad-beam its beam; off-path moves it 10 mm across
  // the path; wrong-count adds 17 copies of it.
  kWrongType,     // The main field a string.
  kBadBeam,       // An edge of beam 7 (locate, scan with edges).
  kAxesOutside,   // Axes x = 1000 mm, outside the travel (axes, locate).
  kWrongCount,    // One beam state too few (beams); tcp_S of two numbers (locate).
  kReachedOff,    // The reached flange 2 mm beside the commanded one (move).
  kOffPath,       // An edge 1 mm off the scanned path (scan with edges).
  kUnknownTool,   // hello names a tool the session does not have.
  kNoCapability,  // hello offers neither locate nor scan.
  kHugeLine,      // A line of 17 MB.
};
// "exit", "close", "hang", "garbage", "not-object", "no-ok", "ok-not-bool",
// "refuse", "overflow", "huge-number", "quaternion", "tcp-outside", "missing-field",
// "wrong-type", "bad-beam", "axes-outside", "wrong-count", "reached-off",
// "off-path", "unknown-tool", "no-capability", "huge-line".
const std::vector<std::pair<FaultKind, const char*>>& FaultKindNames();
StatusOr<FaultKind> ParseFaultKind(const std::string& name);

struct CellServerOptions {
  bool offer_locate = true;
  bool offer_scan = true;
  // The tool mounted at the start (hello says it).
  std::string mounted_tool;
  // The routine run for `locate` requests.
  LocateOptions locate;
  // Answer this many requests, then end with kExit. < 0: no limit.
  int fail_after = -1;
  FaultKind fault = FaultKind::kNone;
  int fault_at = 1;  // 1-based request index from which the fault applies.
};

enum class ServeEnd {
  kBye,    // The client said bye or closed the connection.
  kExit,   // fail_after or an exit fault: the program should exit (status 3).
  kClose,  // A close fault: close the output, then wait for the input to end.
  kHang,   // A hang fault: the program should never answer again.
};

// Serves requests until one of the ends above; fails only when the channel
// does (a write to a closed client).
StatusOr<ServeEnd> ServeCell(Cell* cell, LineChannel* channel, const CellServerOptions& options);
// The same for a fixed-beam unit of `sensor`: hello says flange `start`,
// options.mounted_tool and capability `pass` only (offer_* are ignored).
StatusOr<ServeEnd> ServePassCell(PassCell* cell, const SensorSpec& sensor, const Pose& start,
                                 LineChannel* channel, const CellServerOptions& options);

}  // namespace beamcal

#endif  // BEAMCAL_DRIVER_CELL_SERVER_H_
