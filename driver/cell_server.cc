#include "driver/cell_server.h"

#include <functional>
#include <nlohmann/json.hpp>
#include <utility>

#include "driver/protocol.h"

namespace beamcal {
namespace {

using protocol::Json;

// An answer's main field, by request: what most faults spoil.
const char* MainField(const std::string& op) {
  if (op == "hello" || op == "move") return "flange";
  if (op == "axes") return "axes";
  if (op == "locate") return "tcp_S";
  if (op == "scan" || op == "pass") return "edges";
  if (op == "beams") return "blocked";
  return nullptr;
}

constexpr const char* kNumberMark = "\"__number__\"";

// Spoils `answer` (to `request`) as `kind` says; false when the kind does
// not apply to this answer (it waits for the next request).
bool Spoil(FaultKind kind, const protocol::Request& request, Json* answer, std::string* line) {
  const std::string& op = request.op;
  const char* number = kind == FaultKind::kOverflow ? "1e999" : "1e300";
  const char* main = MainField(op);
  const bool has_edges = answer->contains("edges") && !(*answer)["edges"].empty();
  switch (kind) {
    case FaultKind::kNone:
    case FaultKind::kExit:
    case FaultKind::kClose:
    case FaultKind::kHang:
      return false;  // Handled by the caller.
    case FaultKind::kGarbage:
      *line = "this is not JSON {";
      return true;
    case FaultKind::kNotObject:
      *line = "[1, 2, 3]";
      return true;
    case FaultKind::kNoOk:
      answer->erase("ok");
      break;
    case FaultKind::kOkNotBool:
      (*answer)["ok"] = "yes";
      break;
    case FaultKind::kRefuse:
      *answer = protocol::RefusalAnswer("fault", "injected fault");
      break;
    case FaultKind::kOverflow:
    case FaultKind::kHugeNumber: {
      if (main == nullptr || op == "beams" || ((op == "scan" || op == "pass") && !has_edges))
        return false;
      Json& field = (*answer)[main];
      if (op == "pass") {
        field[0]["flange"]["p"][0] = "__number__";
      } else if (op == "scan") {
        field[0]["axes"]["x"] = "__number__";
      } else if (field.is_array()) {
        field[0] = "__number__";
      } else if (field.contains("p")) {
        field["p"][0] = "__number__";
      } else {
        field["x"] = "__number__";
      }
      break;
    }
    case FaultKind::kQuaternion: {
      if (op != "hello" && op != "move" && !(op == "pass" && has_edges)) return false;
      Json& flange = op == "pass" ? (*answer)["edges"][0]["flange"] : (*answer)["flange"];
      for (int i = 0; i < 4; ++i) flange["q_wxyz"][i] = 1.1 * flange["q_wxyz"][i].get<double>();
      break;
    }
    case FaultKind::kTcpOutside:
      if (op != "locate") return false;
      (*answer)["tcp_S"][0] = (*answer)["axes"]["x"].get<double>() + 500.0;
      break;
    case FaultKind::kMissingField:
      if (main == nullptr) return false;
      answer->erase(main);
      break;
    case FaultKind::kWrongType:
      if (main == nullptr) return false;
      (*answer)[main] = "oops";
      break;
    case FaultKind::kBadBeam:
      if (!has_edges) return false;
      (*answer)["edges"][0]["beam"] = 7;
      break;
    case FaultKind::kAxesOutside:
      if (!answer->contains("axes")) return false;
      (*answer)["axes"]["x"] = 1000.0;
      break;
    case FaultKind::kWrongCount:
      if (op == "beams") {
        (*answer)["blocked"].erase((*answer)["blocked"].size() - 1);
      } else if (op == "locate") {
        (*answer)["tcp_S"].erase(2);
      } else if (op == "pass" && has_edges) {
        // More transitions than 8 beams can make on one pass.
        const Json first = (*answer)["edges"][0];
        for (int i = 0; i < 17; ++i) (*answer)["edges"].push_back(first);
      } else {
        return false;
      }
      break;
    case FaultKind::kReachedOff:
      if (op != "move") return false;
      (*answer)["flange"]["p"][0] = (*answer)["flange"]["p"][0].get<double>() + 2.0;
      break;
    case FaultKind::kOffPath:
      if (op == "pass" && has_edges) {
        // 10 mm across the commanded path.
        const Eigen::Vector3d along = request.pass_to.translation - request.pass_from.translation;
        Eigen::Vector3d across = along.unitOrthogonal();
        Json& p = (*answer)["edges"][0]["flange"]["p"];
        for (int i = 0; i < 3; ++i) p[i] = p[i].get<double>() + 10.0 * across[i];
        break;
      }
      if (op != "scan" || !has_edges) return false;
      (*answer)["edges"][0]["axes"]["theta_deg"] =
          (*answer)["edges"][0]["axes"]["theta_deg"].get<double>() + 1.0;
      (*answer)["edges"][0]["axes"]["y"] = (*answer)["edges"][0]["axes"]["y"].get<double>() + 1.0;
      break;
    case FaultKind::kUnknownTool:
      if (op != "hello") return false;
      (*answer)["tool"] = "no-such-tool";
      break;
    case FaultKind::kNoCapability:
      if (op != "hello") return false;
      (*answer)["capabilities"] = Json::array();
      break;
    case FaultKind::kHugeLine:
      *line = std::string(17 << 20, ' ');
      return true;
  }
  *line = answer->dump();
  const size_t mark = line->find(kNumberMark);
  if (mark != std::string::npos) line->replace(mark, std::string(kNumberMark).size(), number);
  return true;
}

// The mounted tool's ball radius.
double RadiusOf(const Cell& cell, const std::string& tool) {
  for (const Tool& t : cell.tools())
    if (t.name == tool) return t.radius;
  return 0.0;  // LocateTcp refuses it.
}

Json Answer(Cell* cell, const protocol::Request& r, const CellServerOptions& options,
            std::string* mounted) {
  if (r.op == "hello") {
    protocol::Hello hello;
    hello.flange = cell->FlangePose();
    hello.tool = *mounted;
    hello.locate = options.offer_locate;
    hello.scan = options.offer_scan;
    Json answer = protocol::HelloAnswer(hello);
    answer["axes"] = protocol::AxesAnswer(cell->Axes())["axes"];
    return answer;
  }
  if (r.op == "mount") {
    const Status s = cell->MountTool(r.tool);
    if (!s.ok()) return protocol::RefusalAnswer("unreachable", s.message());
    *mounted = r.tool;
    return protocol::OkAnswer();
  }
  if (r.op == "move") {
    const Status s = cell->MoveFlange(r.flange);
    if (!s.ok()) return protocol::RefusalAnswer("unreachable", s.message());
    return protocol::MoveAnswer(cell->FlangePose());
  }
  if (r.op == "axes") {
    const Status s = cell->MoveAxes(r.axes);
    if (!s.ok()) return protocol::RefusalAnswer("out_of_travel", s.message());
    return protocol::AxesAnswer(cell->Axes());
  }
  if (r.op == "locate") {
    if (!options.offer_locate)
      return protocol::RefusalAnswer("fault", "this driver does not offer locate");
    const LocateResult located =
        LocateTcp(cell, RadiusOf(*cell, *mounted), r.locate, options.locate);
    if (!located.ok())
      return protocol::RefusalAnswer(
          located.error == LocateError::kOutOfTravel ? "out_of_travel" : "not_found",
          located.message);
    return protocol::LocateAnswer(located);
  }
  if (!options.offer_scan && (r.op == "scan" || r.op == "beams"))
    return protocol::RefusalAnswer("fault", "this driver does not offer scan");
  if (r.op == "scan") {
    StatusOr<std::vector<Edge>> edges = cell->Scan(r.axis, r.to);
    if (!edges.ok()) return protocol::RefusalAnswer("out_of_travel", edges.status().message());
    return protocol::ScanAnswer(*edges);
  }
  if (r.op == "beams") {
    StatusOr<std::vector<bool>> blocked = cell->ReadBeams();
    if (!blocked.ok()) return protocol::RefusalAnswer("fault", blocked.status().message());
    return protocol::BeamsAnswer(*blocked);
  }
  return protocol::OkAnswer();  // bye
}

}  // namespace

const std::vector<std::pair<FaultKind, const char*>>& FaultKindNames() {
  static const std::vector<std::pair<FaultKind, const char*>> names = {
      {FaultKind::kExit, "exit"},
      {FaultKind::kClose, "close"},
      {FaultKind::kHang, "hang"},
      {FaultKind::kGarbage, "garbage"},
      {FaultKind::kNotObject, "not-object"},
      {FaultKind::kNoOk, "no-ok"},
      {FaultKind::kOkNotBool, "ok-not-bool"},
      {FaultKind::kRefuse, "refuse"},
      {FaultKind::kOverflow, "overflow"},
      {FaultKind::kHugeNumber, "huge-number"},
      {FaultKind::kQuaternion, "quaternion"},
      {FaultKind::kTcpOutside, "tcp-outside"},
      {FaultKind::kMissingField, "missing-field"},
      {FaultKind::kWrongType, "wrong-type"},
      {FaultKind::kBadBeam, "bad-beam"},
      {FaultKind::kAxesOutside, "axes-outside"},
      {FaultKind::kWrongCount, "wrong-count"},
      {FaultKind::kReachedOff, "reached-off"},
      {FaultKind::kOffPath, "off-path"},
      {FaultKind::kUnknownTool, "unknown-tool"},
      {FaultKind::kNoCapability, "no-capability"},
      {FaultKind::kHugeLine, "huge-line"},
  };
  return names;
}

StatusOr<FaultKind> ParseFaultKind(const std::string& name) {
  if (name.empty() || name == "none") return FaultKind::kNone;
  std::string known;
  for (const auto& [kind, n] : FaultKindNames()) {
    if (name == n) return kind;
    known += (known.empty() ? "" : ", ") + std::string(n);
  }
  return Status::InvalidInput("unknown fault \"" + name + "\" (" + known + ")");
}

namespace {

// The loop of both servers: `answer` answers a request read for `sensor`.
StatusOr<ServeEnd> Serve(const SensorSpec& sensor,
                         const std::function<Json(const protocol::Request&, std::string*)>& answer,
                         LineChannel* channel, const CellServerOptions& options) {
  std::string mounted = options.mounted_tool;
  bool fault_done = options.fault == FaultKind::kNone;
  constexpr double kForever = 1e9;  // s: the client decides how long a session lasts.
  for (int n = 1;; ++n) {
    StatusOr<std::string> line = channel->ReadLine(kForever);
    if (!line.ok()) return ServeEnd::kBye;  // The client is gone.
    if (options.fail_after >= 0 && n > options.fail_after) return ServeEnd::kExit;
    json::Context ctx;
    ctx.file = "request " + std::to_string(n);
    protocol::Request request;
    Json reply;
    Status read;
    try {
      read = protocol::ReadRequest(Json::parse(*line), sensor, ctx, &request);
    } catch (const nlohmann::json::exception& e) {
      read = ctx.Error("", std::string("not valid JSON (") + e.what() + ")");
    }
    reply =
        read.ok() ? answer(request, &mounted) : protocol::RefusalAnswer("fault", read.message());
    std::string text = reply.dump();
    if (!fault_done && n >= options.fault_at) {
      if (options.fault == FaultKind::kExit) return ServeEnd::kExit;
      if (options.fault == FaultKind::kClose) return ServeEnd::kClose;
      if (options.fault == FaultKind::kHang) return ServeEnd::kHang;
      fault_done = Spoil(options.fault, request, &reply, &text);
    }
    BEAMCAL_RETURN_IF_ERROR(channel->WriteLine(text, kForever));
    if (request.op == "bye") return ServeEnd::kBye;
  }
}

// A fixed-beam unit's answers: hello (capability pass), mount of its one
// tool, pass, bye; the actuated sensor's requests are refused.
Json FixedBeamAnswer(PassCell* cell, const Pose& start, const protocol::Request& r,
                     const std::string& mounted) {
  if (r.op == "hello") {
    protocol::Hello hello;
    hello.flange = start;
    hello.tool = mounted;
    hello.pass = true;
    return protocol::HelloAnswer(hello);
  }
  if (r.op == "mount") {
    if (r.tool == mounted) return protocol::OkAnswer();
    return protocol::RefusalAnswer("unreachable",
                                   "this unit has only the tool \"" + mounted + "\"");
  }
  if (r.op == "pass") {
    StatusOr<std::vector<Edge>> edges = cell->Pass(r.pass_from, r.pass_to, r.speed_mm_s);
    if (!edges.ok()) return protocol::RefusalAnswer("unreachable", edges.status().message());
    return protocol::PassAnswer(*edges);
  }
  if (r.op == "bye") return protocol::OkAnswer();
  return protocol::RefusalAnswer("fault", "a fixed-beam unit offers only pass, not " + r.op);
}

}  // namespace

StatusOr<ServeEnd> ServeCell(Cell* cell, LineChannel* channel, const CellServerOptions& options) {
  return Serve(
      cell->sensor(),
      [&](const protocol::Request& r, std::string* mounted) {
        return Answer(cell, r, options, mounted);
      },
      channel, options);
}

StatusOr<ServeEnd> ServePassCell(PassCell* cell, const SensorSpec& sensor, const Pose& start,
                                 LineChannel* channel, const CellServerOptions& options) {
  return Serve(
      sensor,
      [&](const protocol::Request& r, std::string* mounted) {
        return FixedBeamAnswer(cell, start, r, *mounted);
      },
      channel, options);
}

}  // namespace beamcal
