// Fuzzes the readers of a driver's answers (driver/protocol.h) as `beamcal
// run` meets them. The input's lines are a driver's answers: in order, to the
// hello of DriverCell::Connect and the conversation of driver_conversation.h
// (the cell stops at its first fault, as it does on a real cell); and each
// line alone to the envelope and every answer reader, and to the driver's
// request reader, and as a fixed-beam unit's pass answer. Each answer is taken (with finite numbers
// only) or refused with a status, never a crash.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "driver/driver_cell.h"
#include "driver/protocol.h"
#include "fuzz/driver_conversation.h"
#include "sim/fixed_beam_cell.h"
#include "sim/scenario.h"

namespace beamcal {
namespace {

// Answers every request with the next line of the input; then the driver is
// gone.
class ScriptedChannel : public LineChannel {
 public:
  explicit ScriptedChannel(std::deque<std::string> answers) : answers_(std::move(answers)) {}
  Status WriteLine(const std::string&, double) override { return Status::Ok(); }
  StatusOr<std::string> ReadLine(double) override {
    if (answers_.empty()) return Status::Failed("the driver closed the connection");
    std::string line = std::move(answers_.front());
    answers_.pop_front();
    return line;
  }
  std::string Describe() const override { return "the fuzzed driver"; }

 private:
  std::deque<std::string> answers_;
};

std::deque<std::string> Lines(const std::string& text) {
  std::deque<std::string> lines;
  size_t begin = 0;
  while (begin < text.size()) {
    const size_t end = std::min(text.find('\n', begin), text.size());
    lines.push_back(text.substr(begin, end - begin));
    begin = end + 1;
  }
  return lines;
}

bool Finite(const SensorAxes& q) { return std::isfinite(q.x + q.y + q.z + q.theta_deg); }

bool Finite(const std::vector<Edge>& edges) {
  for (const Edge& e : edges)
    if (!Finite(e.axes)) return false;
  return true;
}

// What a reader accepts holds finite numbers only.
void ReadAlone(const std::string& line, const Session& cell) {
  const protocol::Json v = protocol::Json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (v.is_discarded()) return;
  const json::Context ctx("answer");
  protocol::Request request;
  protocol::ReadRequest(v, cell.sensor, ctx, &request);
  if (!protocol::CheckOk(v, ctx).ok()) return;
  protocol::Hello hello;
  if (protocol::ReadHello(v, cell.tools, ctx, &hello).ok() && !hello.flange.translation.allFinite())
    std::abort();
  Pose reached;
  if (protocol::ReadMoved(v, ctx, &reached).ok() &&
      !(reached.translation.allFinite() && reached.rotation.coeffs().allFinite()))
    std::abort();
  SensorAxes q;
  if (protocol::ReadAxesAnswer(v, cell.sensor, ctx, &q).ok() && !Finite(q)) std::abort();
  LocateResult located;
  if (protocol::ReadLocated(v, cell.sensor, ctx, &located).ok() &&
      !(located.tcp_in_sensor.allFinite() && Finite(located.axes) && Finite(located.edges)))
    std::abort();
  std::vector<Edge> edges;
  if (protocol::ReadScanned(v, cell.sensor, ctx, &edges).ok() && !Finite(edges)) std::abort();
  std::vector<bool> blocked;
  protocol::ReadBeams(v, cell.sensor, ctx, &blocked);
}

// The same line as a fixed-beam unit's answer to one pass across its fork:
// what the reader takes has a finite latched flange per edge.
void ReadPassAlone(const std::string& line) {
  static const Session fork = ForkScenario(ForkGeometry()).SessionSkeleton();
  static const Pose from(Eigen::Quaterniond(0.0, 1.0, 0.0, 0.0),
                         Eigen::Vector3d(-25.0, 0.0, 200.0));
  static const Pose to(from.rotation, Eigen::Vector3d(25.0, 0.0, 200.0));
  const protocol::Json v = protocol::Json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (v.is_discarded() || !protocol::CheckOk(v, json::Context("answer")).ok()) return;
  std::vector<Edge> edges;
  if (!protocol::ReadPassed(v, fork.sensor, from, to, 100.0, json::Context("answer"), &edges).ok())
    return;
  for (const Edge& e : edges)
    if (!e.base_from_flange || !e.base_from_flange->translation.allFinite() ||
        !e.base_from_flange->rotation.coeffs().allFinite())
      std::abort();
}

}  // namespace
}  // namespace beamcal

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace beamcal;  // NOLINT
  static const Scenario scenario = PaperScenario();
  static const Session cell = scenario.SessionSkeleton();
  std::deque<std::string> lines = Lines(std::string(reinterpret_cast<const char*>(data), size));
  for (const std::string& line : lines) {
    ReadAlone(line, cell);
    ReadPassAlone(line);
  }

  StatusOr<std::unique_ptr<DriverCell>> driver = DriverCell::Connect(
      std::make_unique<ScriptedChannel>(std::move(lines)), cell, DriverCellOptions());
  if (!driver.ok()) {
    if (driver.status().ok()) std::abort();
    return 0;
  }
  Converse(scenario, driver->get());
  return 0;
}
