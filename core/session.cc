#include "core/session.h"

#include <cmath>

namespace beamcal {

const char* ScanAxisName(ScanAxis axis) {
  switch (axis) {
    case ScanAxis::kX:
      return "x";
    case ScanAxis::kY:
      return "y";
    case ScanAxis::kZ:
      return "z";
    case ScanAxis::kTheta:
      return "theta";
    case ScanAxis::kUnknown:
      break;
  }
  return "";
}

BeamLine BeamLineAtDeg(double deg) {
  BeamLine line;
  line.direction = Eigen::Vector3d(std::cos(deg * kDegToRad), std::sin(deg * kDegToRad), 0.0);
  return line;
}

BeamLine SensorSpec::Beam(int k) const {
  return beams.empty() ? BeamLineAtDeg(beams_deg[k]) : beams[k];
}

void AddTruthError(const Session& session, CalibrationResult* result) {
  if (!session.truth) return;
  const Truth& truth = *session.truth;
  TruthError error;
  for (const ToolResult& tool : result->tools) {
    if (const Eigen::Vector3d* t = truth.Tool(tool.name))
      error.tool_offset_mm.emplace_back(tool.name, tool.offset - *t);
  }
  error.sensor_p_mm =
      (result->base_from_sensor.translation - truth.base_from_sensor.translation).norm();
  error.sensor_rot_deg =
      RotationErrorDeg(result->base_from_sensor.rotation, truth.base_from_sensor.rotation);
  result->truth_error = error;
}

}  // namespace beamcal
