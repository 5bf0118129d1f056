// A Cell over the driver protocol (FORMAT.md, "Running a cell"): every
// operation is one request and its one answer on a LineChannel, each answer
// validated like a session file before anything is used (protocol.h). A
// driver with capability `locate` runs its own locate routine; one with only
// `scan` is located by beamcal's (locate/) over axes, scan and beams; one
// with `pass` is a fixed-beam unit (PassCell).
//
// Requests are numbered from 1 in the order sent; every error names its
// request: "request 17 (locate): driver \"...\" exited with status 3". Any
// fault (no answer in time, a closed connection, invalid JSON, a refusal, a
// bad value) is final: the cell refuses every later request, so that nothing
// is commanded on a cell in an unknown state.
#ifndef BEAMCAL_DRIVER_DRIVER_CELL_H_
#define BEAMCAL_DRIVER_DRIVER_CELL_H_

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/cell.h"
#include "core/session.h"
#include "core/status.h"
#include "driver/line_channel.h"
#include "driver/protocol.h"

namespace beamcal {

struct DriverCellOptions {
  // Longest wait for one answer (and for a request to be taken), s. > 0.
  double timeout_s = 120.0;
  // Sees every line sent (true) and received (false), for a person watching.
  std::function<void(int request, bool sent, const std::string& line)> transcript;
  // Asked before each request; true stops the run there (a signal arrived):
  // the request is not sent, and the cell fails with "stopped".
  std::function<bool()> stop_requested;
};

class DriverCell : public Cell, public PassCell {
 public:
  // Says hello over `channel`. `session` (sensor and tools) is the cell the
  // driver must match. Fails (kFailed) on any fault of the driver or its
  // answer.
  static StatusOr<std::unique_ptr<DriverCell>> Connect(std::unique_ptr<LineChannel> channel,
                                                       const Session& session,
                                                       const DriverCellOptions& options);
  // Says bye if nothing has failed.
  ~DriverCell() override;

  const SensorSpec& sensor() const override { return sensor_; }
  const std::vector<Tool>& tools() const override { return tools_; }
  Status MountTool(const std::string& name) override;
  Status MoveFlange(const Pose& base_from_flange) override;
  // The pose the driver last reported (hello, or a move's reached pose).
  Pose FlangePose() const override { return flange_; }
  Status MoveAxes(const SensorAxes& q) override;
  // The axes last reported (hello's optional axes, an axes move, a scan's
  // end, a locate's axes). Before any report: (0, 0, the travel's lowest z,
  // 0), so that the first lowering before a move goes all the way down.
  SensorAxes Axes() const override { return axes_; }
  StatusOr<std::vector<bool>> ReadBeams() override;
  StatusOr<std::vector<Edge>> Scan(ScanAxis axis, double to) override;
  bool HasOwnLocate() const override { return hello_.locate; }
  LocateResult Locate(const LocateRequest& request) override;
  // A `pass` request; its answer validated by protocol::ReadPassed. The
  // flange is then at `to`.
  StatusOr<std::vector<Edge>> Pass(const Pose& from, const Pose& to, double speed_mm_s) override;
  // Wall-clock time since the connection, s.
  double ElapsedSeconds() const override;

  const protocol::Hello& hello() const { return hello_; }
  // The number of requests sent so far, and the last one: "request 9 (move)".
  int requests() const { return requests_; }
  const std::string& last_request() const { return last_request_; }
  // The first fault, if any (later requests are refused with it).
  const Status& fault() const { return fault_; }

 private:
  DriverCell(std::unique_ptr<LineChannel> channel, const Session& session,
             const DriverCellOptions& options);
  // Sends `request` and returns its answer once CheckOk passes; `read`
  // validates the contents. Any failure becomes the cell's fault.
  Status Exchange(const protocol::Json& request,
                  const std::function<Status(const protocol::Json&, const json::Context&)>& read);

  std::unique_ptr<LineChannel> channel_;
  SensorSpec sensor_;
  std::vector<Tool> tools_;
  DriverCellOptions options_;
  protocol::Hello hello_;
  Pose flange_;
  SensorAxes axes_;
  int requests_ = 0;
  std::string last_request_;
  Status fault_;
  std::chrono::steady_clock::time_point start_;
};

// The channel of --driver: "exec:COMMAND" (a child process through /bin/sh
// -c) or "tcp:HOST:PORT". InvalidInput for another form.
StatusOr<std::unique_ptr<LineChannel>> OpenDriverChannel(const std::string& spec, double timeout_s);

}  // namespace beamcal

#endif  // BEAMCAL_DRIVER_DRIVER_CELL_H_
