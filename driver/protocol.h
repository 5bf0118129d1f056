// The driver protocol of FORMAT.md ("Running a cell"), both ends: the
// requests beamcal sends and the answers a driver gives, as JSON values, and
// their readers. Every reader validates like the session reader (the same
// field helpers): finite numbers, unit quaternions, axes inside the travel,
// beams that exist, a located TCP inside the sensor; a problem is
// InvalidInput naming the request and the field:
//   answer to request 17 (locate): tcp_S: ...
#ifndef BEAMCAL_DRIVER_PROTOCOL_H_
#define BEAMCAL_DRIVER_PROTOCOL_H_

#include <optional>
#include <string>
#include <vector>

#include "core/cell.h"
#include "core/geometry.h"
#include "core/json_reader.h"
#include "core/session.h"
#include "core/status.h"

namespace beamcal {
namespace protocol {

using json::Json;

constexpr const char* kName = "beamcal-driver";
constexpr int kVersion = 1;

// One request, as the driver reads it.
struct Request {
  std::string op;                      // hello, mount, move, axes, locate, scan, beams, pass, bye.
  std::string tool;                    // mount.
  Pose flange;                         // move.
  SensorAxes axes;                     // axes.
  LocateRequest locate;                // locate.
  ScanAxis axis = ScanAxis::kUnknown;  // scan.
  double to = 0.0;                     // scan.
  Pose pass_from, pass_to;             // pass.
  double speed_mm_s = 0.0;             // pass.
};

Json HelloRequest();
Json MountRequest(const std::string& tool);
Json MoveRequest(const Pose& base_from_flange);
Json AxesRequest(const SensorAxes& q);
Json LocateRequestJson(const LocateRequest& request);
Json ScanRequest(ScanAxis axis, double to);
Json BeamsRequest();
Json PassRequest(const Pose& from, const Pose& to, double speed_mm_s);
Json ByeRequest();

// Reads a request for a cell with `sensor` (axes checked against its travel).
Status ReadRequest(const Json& v, const SensorSpec& sensor, const json::Context& ctx,
                   Request* request);

// What a driver says about itself.
struct Hello {
  Pose flange;
  std::optional<std::string> tool;  // The mounted tool, if the driver knows.
  bool locate = false;              // Capabilities.
  bool scan = false;
  bool pass = false;  // A fixed-beam unit.
};

// Answers. `Ok()` is {"ok": true}; a refusal {"ok": false, "error": ...,
// "message": ...}.
Json OkAnswer();
Json RefusalAnswer(const std::string& error, const std::string& message);
Json HelloAnswer(const Hello& hello);
Json MoveAnswer(const Pose& reached);
Json AxesAnswer(const SensorAxes& q);
Json LocateAnswer(const LocateResult& located);
Json ScanAnswer(const std::vector<Edge>& edges);
Json BeamsAnswer(const std::vector<bool>& blocked);
// Each edge with beam, blocked, flange and (if known) flange_velocity.
Json PassAnswer(const std::vector<Edge>& edges);

// The envelope of every answer: an object with "ok": true. A refusal is
// kFailed with its error and message (a driver fault, not bad input).
Status CheckOk(const Json& v, const json::Context& ctx);
// The answers' contents; `sensor` and the session's tools bound them.
Status ReadHello(const Json& v, const std::vector<Tool>& tools, const json::Context& ctx,
                 Hello* hello);
Status ReadMoved(const Json& v, const json::Context& ctx, Pose* reached);
Status ReadAxesAnswer(const Json& v, const SensorSpec& sensor, const json::Context& ctx,
                      SensorAxes* q);
// A located TCP must lie inside the sensor: within the sensing circle of the
// axes it was located at, and no further above or below their beam plane
// than the sensing radius.
Status ReadLocated(const Json& v, const SensorSpec& sensor, const json::Context& ctx,
                   LocateResult* located);
Status ReadScanned(const Json& v, const SensorSpec& sensor, const json::Context& ctx,
                   std::vector<Edge>* edges);
Status ReadBeams(const Json& v, const SensorSpec& sensor, const json::Context& ctx,
                 std::vector<bool>* blocked);

// How far a latched flange may lie off the commanded straight segment, mm:
// kPassSlackMm plus the distance covered in kPassLateS at the commanded
// speed. A latch comes late by the signal latency (1-5 ms on these units,
// issue 15) plus jitter, and the robot's path is off by its repeatability
// (0.02-0.1 mm): 10 ms, twice the worst latency, and 0.5 mm hold both with
// room; 1.5 mm at 100 mm/s. A pose further off is not on this pass.
constexpr double kPassSlackMm = 0.5;
constexpr double kPassLateS = 0.010;
// How far a latched flange's rotation may differ from the commanded one,
// deg: a straight pass keeps the orientation, and a robot holds it to its
// repeatability (~0.01 deg); 0.05 deg is five times that.
constexpr double kPassTurnToleranceDeg = 0.05;
// A latched flange velocity must be the commanded move's: within this angle
// of its direction, and its speed within this range of the commanded one
// (slower where a latch falls in the move's acceleration, a little faster
// where a controller overshoots). A velocity outside is not this pass's.
constexpr double kPassVelocityAngleDeg = 5.0;
constexpr double kPassSpeedRange[2] = {0.05, 1.2};

// The answer to pass(from, to, speed_mm_s) of a sensor without travel:
// `edges` an array of at most two transitions per beam (a convex tool
// blocks a beam line over one stretch of a straight pass: per beam
// [blocked], [clear] or [blocked, clear]); each edge's beam exists,
// `blocked` is a boolean, `flange` a POSE (unit quaternion) required, with
// the commanded rotation (kPassTurnToleranceDeg) and its position on the
// commanded segment (see kPassSlackMm); `flange_velocity` optional, and
// where given the commanded move's (kPassVelocityAngleDeg,
// kPassSpeedRange); where absent the commanded velocity is filled in.
Status ReadPassed(const Json& v, const SensorSpec& sensor, const Pose& from, const Pose& to,
                  double speed_mm_s, const json::Context& ctx, std::vector<Edge>* edges);

}  // namespace protocol
}  // namespace beamcal

#endif  // BEAMCAL_DRIVER_PROTOCOL_H_
