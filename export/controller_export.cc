#include "export/controller_export.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "core/json_writer.h"

namespace beamcal {
namespace {

constexpr const char* kNames[] = {"kuka", "abb", "fanuc", "yaskawa", "ur"};

// Fixed-point text with `decimals` digits; "-0.000" is written "0.000" so that
// a zero angle never reads as a sign to a person pasting it.
std::string Num(double v, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, v);
  std::string s = buffer;
  if (s.find_first_not_of("-0.") == std::string::npos && s[0] == '-') s.erase(0, 1);
  return s;
}
constexpr int kMmDecimals = 6;   // 1 nm.
constexpr int kDegDecimals = 9;  // 1.7e-11 rad.

std::string KukaFrame(const Pose& pose) {
  const FixedXyzFrame f = ToFixedXyz(pose);
  return "{X " + Num(f.position_mm.x(), kMmDecimals) + ",Y " + Num(f.position_mm.y(), kMmDecimals) +
         ",Z " + Num(f.position_mm.z(), kMmDecimals) + ",A " + Num(f.angles_deg.z(), kDegDecimals) +
         ",B " + Num(f.angles_deg.y(), kDegDecimals) + ",C " + Num(f.angles_deg.x(), kDegDecimals) +
         "}";
}

std::string AbbPose(const Pose& pose) {
  const AbbFrame f = ToAbb(pose);
  return "[[" + Num(f.trans_mm.x(), kMmDecimals) + "," + Num(f.trans_mm.y(), kMmDecimals) + "," +
         Num(f.trans_mm.z(), kMmDecimals) + "],[" + Num(f.rot[0], 12) + "," + Num(f.rot[1], 12) +
         "," + Num(f.rot[2], 12) + "," + Num(f.rot[3], 12) + "]]";
}

// "X 1.0 Y 2.0 ..." with the given names for the three angles about x, y, z.
std::string XyzAngles(const Pose& pose, const char* x_name, const char* y_name,
                      const char* z_name) {
  const FixedXyzFrame f = ToFixedXyz(pose);
  return "X " + Num(f.position_mm.x(), kMmDecimals) + "  Y " + Num(f.position_mm.y(), kMmDecimals) +
         "  Z " + Num(f.position_mm.z(), kMmDecimals) + "  " + x_name + " " +
         Num(f.angles_deg.x(), kDegDecimals) + "  " + y_name + " " +
         Num(f.angles_deg.y(), kDegDecimals) + "  " + z_name + " " +
         Num(f.angles_deg.z(), kDegDecimals);
}

std::string UrPose(const Pose& pose) {
  const std::array<double, 6> v = ToUr(pose);
  std::string s = "p[";
  for (int i = 0; i < 6; ++i) s += (i ? ", " : "") + Num(v[i], i < 3 ? 9 : 12);
  return s + "]";
}

std::string Kuka(const ExportFrames& f, int slot) {
  const std::string n = std::to_string(slot);
  return "; beamcal: tool \"" + f.tool +
         "\" and the sensor frame H_S^B, for KRL ($config.dat or\n"
         "; Start-up > Calibrate > Tool / Base > Numeric input). mm and degrees;\n"
         "; A about Z, B about Y, C about X: R = Rz(A) Ry(B) Rx(C).\n"
         "TOOL_DATA[" +
         n + "]=" + KukaFrame(f.flange_from_tool) + "\n" + "BASE_DATA[" + n +
         "]=" + KukaFrame(f.base_from_sensor) + "\n";
}

std::string Abb(const ExportFrames& f) {
  return "! beamcal: tool \"" + f.tool +
         "\" and the sensor frame H_S^B, for RAPID.\n"
         "! mm and a unit quaternion [q1,q2,q3,q4] = [w,x,y,z].\n"
         "! beamcal measures no load: tload below is tool0's; enter the tool's mass and\n"
         "! centre of gravity (or run LoadIdentify) before moving a payload with it.\n"
         "PERS tooldata beamcal_" +
         f.tool + ":=[TRUE," + AbbPose(f.flange_from_tool) +
         ",[0.001,[0,0,0.001],[1,0,0,0],0,0,0]];\n"
         "PERS wobjdata beamcal_sensor:=[FALSE,TRUE,\"\"," +
         AbbPose(f.base_from_sensor) + ",[[0,0,0],[1,0,0,0]]];\n";
}

std::string Fanuc(const ExportFrames& f, int slot) {
  const std::string n = std::to_string(slot);
  constexpr int kScratch = 99;  // The position register the program writes through.
  const std::string pr = "PR[" + std::to_string(kScratch);
  std::ostringstream out;
  int line = 0;
  auto emit = [&](const std::string& text) { out << "  " << ++line << ":  " << text << " ;\n"; };
  auto frame = [&](const Pose& pose, const std::string& target) {
    const FixedXyzFrame x = ToFixedXyz(pose);
    emit(pr + "]=LPOS");
    for (int i = 0; i < 3; ++i)
      emit(pr + "," + std::to_string(i + 1) + "]=" + Num(x.position_mm[i], kMmDecimals));
    for (int i = 0; i < 3; ++i)
      emit(pr + "," + std::to_string(i + 4) + "]=" + Num(x.angles_deg[i], kDegDecimals));
    emit(target + "=" + pr + "]");
  };
  out << "/PROG  BEAMCAL_FRAMES\n/ATTR\nCOMMENT\t\t= \"beamcal export\";\n/MN\n";
  emit("! beamcal: tool " + f.tool + ", sensor frame");
  emit("! mm, deg; W about X, P about Y, R about Z");
  emit("! writes through PR[" + std::to_string(kScratch) + "]");
  frame(f.flange_from_tool, "UTOOL[" + n + "]");
  frame(f.base_from_sensor, "UFRAME[" + n + "]");
  out << "/POS\n/END\n";
  out << "! Direct entry (SETUP > Frames > Direct Entry), the same numbers:\n";
  out << "! UTOOL " << n << ":  " << XyzAngles(f.flange_from_tool, "W", "P", "R") << "\n";
  out << "! UFRAME " << n << ": " << XyzAngles(f.base_from_sensor, "W", "P", "R") << "\n";
  return out.str();
}

std::string Yaskawa(const ExportFrames& f, int slot) {
  // The pendant teaches a user frame by three points: the origin, a point on
  // its +x axis and one in its xy-plane (+y side), all in robot coordinates.
  constexpr double kArmMm = 100.0;
  const Pose& s = f.base_from_sensor;
  auto point = [&](const Eigen::Vector3d& in_sensor) {
    const Eigen::Vector3d p = s * in_sensor;
    return "X " + Num(p.x(), kMmDecimals) + "  Y " + Num(p.y(), kMmDecimals) + "  Z " +
           Num(p.z(), kMmDecimals);
  };
  const std::string n = std::to_string(slot);
  return "// beamcal: tool \"" + f.tool +
         "\" and the sensor frame H_S^B, for YRC/DX.\n"
         "// mm and degrees; R = Rz(Rz) Ry(Ry) Rx(Rx).\n"
         "// Tool file " +
         n +
         " (tool data; beamcal measures no weight or centre of gravity):\n"
         "TOOL " +
         n + ":  " + XyzAngles(f.flange_from_tool, "Rx", "Ry", "Rz") + "\n" + "// User frame " + n +
         " as a pose:\n"
         "UF " +
         n + ":    " + XyzAngles(s, "Rx", "Ry", "Rz") + "\n" + "// User frame " + n +
         " taught by three points (robot coordinates, " + Num(kArmMm, 0) +
         " mm arms):\n"
         "ORG: " +
         point(Eigen::Vector3d::Zero()) + "\n" + "XX:  " + point(Eigen::Vector3d(kArmMm, 0, 0)) +
         "\n" + "XY:  " + point(Eigen::Vector3d(0, kArmMm, 0)) + "\n";
}

std::string Ur(const ExportFrames& f) {
  return "# beamcal: tool \"" + f.tool +
         "\" and the sensor frame H_S^B, for URScript.\n"
         "# metres and a rotation vector in radians.\n"
         "set_tcp(" +
         UrPose(f.flange_from_tool) + ")\n" +
         "global beamcal_sensor = " + UrPose(f.base_from_sensor) + "\n";
}

json::Json FixedXyzJson(const Pose& pose, const char* names[6]) {
  const FixedXyzFrame f = ToFixedXyz(pose);
  json::Json j = json::Json::object();
  j[names[0]] = f.position_mm.x();
  j[names[1]] = f.position_mm.y();
  j[names[2]] = f.position_mm.z();
  j[names[3]] = f.angles_deg.x();
  j[names[4]] = f.angles_deg.y();
  j[names[5]] = f.angles_deg.z();
  return j;
}

json::Json KukaJson(const Pose& pose) {
  const FixedXyzFrame f = ToFixedXyz(pose);
  return {{"X", f.position_mm.x()}, {"Y", f.position_mm.y()}, {"Z", f.position_mm.z()},
          {"A", f.angles_deg.z()},  {"B", f.angles_deg.y()},  {"C", f.angles_deg.x()}};
}

json::Json AbbJson(const Pose& pose) {
  const AbbFrame f = ToAbb(pose);
  return {{"trans", json::Vec(f.trans_mm)}, {"rot", f.rot}};
}

}  // namespace

const char* ControllerName(Controller controller) { return kNames[static_cast<int>(controller)]; }

std::optional<Controller> ControllerFromName(const std::string& name) {
  for (int i = 0; i < 5; ++i)
    if (name == kNames[i]) return static_cast<Controller>(i);
  return std::nullopt;
}

StatusOr<ExportFrames> FramesFromResult(const CalibrationResult& result, const std::string& tool) {
  if (result.tools.empty()) return Status::InvalidInput("the result has no tools to export");
  const ToolResult* found = tool.empty() ? &result.tools.front() : nullptr;
  std::string names;
  for (const ToolResult& t : result.tools) {
    if (t.name == tool) found = &t;
    names += (names.empty() ? "" : ", ") + t.name;
  }
  if (!found)
    return Status::InvalidInput("no tool \"" + tool + "\" in the result (it has " + names + ")");
  // A partial result (--allow-partial) holds its undetermined values where
  // the gauge left them: a controller must not get them as a frame.
  if (!result.unobservable.empty()) {
    std::string what;
    for (const std::string& u : result.unobservable) what += (what.empty() ? "" : "; ") + u;
    return Status::Unobservable(
        "the result is partial, and export needs every value of the tool and the sensor frame "
        "determined: " +
        what);
  }
  ExportFrames frames;
  frames.tool = found->name;
  frames.flange_from_tool = Pose(Eigen::Quaterniond::Identity(), found->offset);
  frames.base_from_sensor = result.base_from_sensor;
  frames.base_from_sensor.rotation.normalize();
  return frames;
}

FixedXyzFrame ToFixedXyz(const Pose& pose) {
  // RpyDegFromRotation is R = Rz(yaw) Ry(pitch) Rx(roll): (roll, pitch, yaw)
  // are the angles about x, y and z.
  return {pose.translation, RpyDegFromRotation(pose.RotationMatrix())};
}

AbbFrame ToAbb(const Pose& pose) {
  Eigen::Quaterniond q = pose.rotation.normalized();
  // q and -q are one rotation; RAPID shows the one with q1 >= 0.
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return {pose.translation, {q.w(), q.x(), q.y(), q.z()}};
}

std::array<double, 6> ToUr(const Pose& pose) {
  const Eigen::Vector3d p = pose.translation / 1000.0;
  const Eigen::Vector3d r = LogSO3(pose.RotationMatrix());
  return {p.x(), p.y(), p.z(), r.x(), r.y(), r.z()};
}

StatusOr<std::string> ExportJson(const ExportFrames& f) {
  const char* fanuc[6] = {"x", "y", "z", "w", "p", "r"};
  const char* yaskawa[6] = {"X", "Y", "Z", "Rx", "Ry", "Rz"};
  json::Json doc = json::Json::object();
  doc["format"] = "beamcal-export";
  doc["version"] = 1;
  doc["tool"] = f.tool;
  doc["kuka"] = {{"tool", KukaJson(f.flange_from_tool)}, {"base", KukaJson(f.base_from_sensor)}};
  doc["abb"] = {{"tooldata", AbbJson(f.flange_from_tool)},
                {"wobjdata", AbbJson(f.base_from_sensor)}};
  doc["fanuc"] = {{"utool", FixedXyzJson(f.flange_from_tool, fanuc)},
                  {"uframe", FixedXyzJson(f.base_from_sensor, fanuc)}};
  doc["yaskawa"] = {{"tool", FixedXyzJson(f.flange_from_tool, yaskawa)},
                    {"user_frame", FixedXyzJson(f.base_from_sensor, yaskawa)}};
  doc["ur"] = {{"tcp", ToUr(f.flange_from_tool)}, {"feature", ToUr(f.base_from_sensor)}};
  return json::DumpFinite(doc);
}

std::string ExportText(Controller controller, const ExportFrames& frames, int slot) {
  switch (controller) {
    case Controller::kKuka:
      return Kuka(frames, slot);
    case Controller::kAbb:
      return Abb(frames);
    case Controller::kFanuc:
      return Fanuc(frames, slot);
    case Controller::kYaskawa:
      return Yaskawa(frames, slot);
    case Controller::kUr:
      return Ur(frames);
  }
  return "";
}

}  // namespace beamcal
