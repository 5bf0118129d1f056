#include "driver/driver_cell.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <utility>

#include "core/axes.h"

namespace beamcal {

using protocol::Json;

namespace {
// How far a reported edge's axes may lie off the commanded scan path (an
// encoder's reading), mm or deg.
constexpr double kPathToleranceMm = 0.01;
}  // namespace

DriverCell::DriverCell(std::unique_ptr<LineChannel> channel, const Session& session,
                       const DriverCellOptions& options)
    : channel_(std::move(channel)),
      sensor_(session.sensor),
      tools_(session.tools),
      options_(options),
      start_(std::chrono::steady_clock::now()) {
  axes_.z = sensor_.travel.z.min;
}

StatusOr<std::unique_ptr<DriverCell>> DriverCell::Connect(std::unique_ptr<LineChannel> channel,
                                                          const Session& session,
                                                          const DriverCellOptions& options) {
  std::unique_ptr<DriverCell> cell(new DriverCell(std::move(channel), session, options));
  BEAMCAL_RETURN_IF_ERROR(
      cell->Exchange(protocol::HelloRequest(), [&](const Json& v, const json::Context& ctx) {
        BEAMCAL_RETURN_IF_ERROR(protocol::ReadHello(v, cell->tools_, ctx, &cell->hello_));
        // A beamcal addition: the sensor's axes now, where the driver knows
        // them (a blind first locate starts there).
        const Json* axes;
        BEAMCAL_RETURN_IF_ERROR(json::Member(v, "axes", false, "", ctx, &axes));
        if (axes)
          BEAMCAL_RETURN_IF_ERROR(
              json::ReadAxes(*axes, "axes", cell->sensor_.travel, ctx, &cell->axes_));
        return Status::Ok();
      }));
  cell->flange_ = cell->hello_.flange;
  return cell;
}

DriverCell::~DriverCell() {
  if (fault_.ok() && requests_ > 0)
    Exchange(protocol::ByeRequest(), [](const Json&, const json::Context&) {
      return Status::Ok();
    }).ok();
}

Status DriverCell::Exchange(const Json& request,
                            const std::function<Status(const Json&, const json::Context&)>& read) {
  if (!fault_.ok()) return fault_;
  const std::string op = request.value("op", "");
  const std::string which = "request " + std::to_string(requests_ + 1) + " (" + op + ")";
  auto fail = [&](const Status& status) {
    fault_ = Status::Failed(status.message());
    return fault_;
  };
  if (options_.stop_requested && options_.stop_requested())
    return fail(Status::Failed("stopped by a signal before " + which));
  ++requests_;
  last_request_ = which;
  const std::string line = request.dump();
  if (options_.transcript) options_.transcript(requests_, true, line);
  Status sent = channel_->WriteLine(line, options_.timeout_s);
  if (!sent.ok()) return fail(sent.WithPrefix(which));
  StatusOr<std::string> answer = channel_->ReadLine(options_.timeout_s);
  if (!answer.ok()) return fail(answer.status().WithPrefix(which));
  if (options_.transcript) options_.transcript(requests_, false, *answer);
  json::Context ctx;
  ctx.file = which;
  ctx.scope = "the answer of " + channel_->Describe();
  Json v;
  try {
    v = Json::parse(*answer);
  } catch (const nlohmann::json::exception& e) {
    return fail(ctx.Error("", std::string("not valid JSON (") + e.what() + ")"));
  }
  const Status ok = protocol::CheckOk(v, ctx);
  if (!ok.ok()) return fail(ok);
  const Status read_status = read(v, ctx);
  if (!read_status.ok()) return fail(read_status);
  return Status::Ok();
}

Status DriverCell::MountTool(const std::string& name) {
  return Exchange(protocol::MountRequest(name),
                  [](const Json&, const json::Context&) { return Status::Ok(); });
}

Status DriverCell::MoveFlange(const Pose& base_from_flange) {
  return Exchange(protocol::MoveRequest(base_from_flange),
                  [&](const Json& v, const json::Context& ctx) {
                    return protocol::ReadMoved(v, ctx, &flange_);
                  });
}

Status DriverCell::MoveAxes(const SensorAxes& q) {
  return Exchange(protocol::AxesRequest(q), [&](const Json& v, const json::Context& ctx) {
    return protocol::ReadAxesAnswer(v, sensor_, ctx, &axes_);
  });
}

StatusOr<std::vector<bool>> DriverCell::ReadBeams() {
  std::vector<bool> blocked;
  BEAMCAL_RETURN_IF_ERROR(
      Exchange(protocol::BeamsRequest(), [&](const Json& v, const json::Context& ctx) {
        return protocol::ReadBeams(v, sensor_, ctx, &blocked);
      }));
  return blocked;
}

StatusOr<std::vector<Edge>> DriverCell::Scan(ScanAxis axis, double to) {
  if (axis == ScanAxis::kUnknown) return Status::InvalidInput("scan refused: no axis given");
  std::vector<Edge> edges;
  BEAMCAL_RETURN_IF_ERROR(Exchange(protocol::ScanRequest(axis, to), [&](const Json& v,
                                                                        const json::Context& ctx) {
    BEAMCAL_RETURN_IF_ERROR(protocol::ReadScanned(v, sensor_, ctx, &edges));
    // An edge lies on the scanned path: the other axes where they were,
    // to an encoder's tolerance.
    const SensorAxes target = WithAxis(axes_, axis, to);
    const double from = AxisValue(axes_, axis);
    for (size_t i = 0; i < edges.size(); ++i) {
      const SensorAxes& q = edges[i].axes;
      const double at = AxisValue(q, axis);
      bool on_path = at >= std::min(from, to) - kPathToleranceMm &&
                     at <= std::max(from, to) + kPathToleranceMm;
      for (const ScanAxis other : {ScanAxis::kX, ScanAxis::kY, ScanAxis::kZ, ScanAxis::kTheta})
        if (other != axis)
          on_path = on_path &&
                    std::abs(AxisValue(q, other) - AxisValue(target, other)) <= kPathToleranceMm;
      if (!on_path)
        return ctx.Error(json::Index("edges", i) + ".axes",
                         "is not on the scanned path along " + std::string(ScanAxisName(axis)) +
                             " from " + json::FormatNumber(from) + " to " + json::FormatNumber(to));
    }
    axes_ = target;
    return Status::Ok();
  }));
  return edges;
}

LocateResult DriverCell::Locate(const LocateRequest& request) {
  LocateResult located;
  const Status status =
      Exchange(protocol::LocateRequestJson(request), [&](const Json& v, const json::Context& ctx) {
        return protocol::ReadLocated(v, sensor_, ctx, &located);
      });
  if (!status.ok()) {
    located = LocateResult();
    located.error = LocateError::kDeviceFault;
    located.message = status.message();
    return located;
  }
  axes_ = located.axes;
  return located;
}

StatusOr<std::vector<Edge>> DriverCell::Pass(const Pose& from, const Pose& to, double speed_mm_s) {
  std::vector<Edge> edges;
  BEAMCAL_RETURN_IF_ERROR(Exchange(
      protocol::PassRequest(from, to, speed_mm_s), [&](const Json& v, const json::Context& ctx) {
        return protocol::ReadPassed(v, sensor_, from, to, speed_mm_s, ctx, &edges);
      }));
  flange_ = to;
  return edges;
}

double DriverCell::ElapsedSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

StatusOr<std::unique_ptr<LineChannel>> OpenDriverChannel(const std::string& spec,
                                                         double timeout_s) {
  if (spec.rfind("exec:", 0) == 0) {
    const std::string command = spec.substr(5);
    if (command.empty()) return Status::InvalidInput("--driver=exec: needs a command");
    StatusOr<std::unique_ptr<ProcessChannel>> process = ProcessChannel::Start(command);
    if (!process.ok()) return process.status();
    return std::unique_ptr<LineChannel>(std::move(process).value());
  }
  if (spec.rfind("tcp:", 0) == 0) {
    const std::string address = spec.substr(4);
    const size_t colon = address.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == address.size())
      return Status::InvalidInput("--driver=" + spec + ": expected tcp:HOST:PORT");
    std::string host = address.substr(0, colon);
    if (host.size() > 2 && host.front() == '[' && host.back() == ']')
      host = host.substr(1, host.size() - 2);  // [::1]:PORT
    return ConnectTcp(host, address.substr(colon + 1), timeout_s);
  }
  return Status::InvalidInput("--driver=" + spec + ": expected exec:COMMAND or tcp:HOST:PORT");
}

}  // namespace beamcal
