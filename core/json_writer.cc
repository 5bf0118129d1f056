#include "core/json_writer.h"

#include <cmath>

namespace beamcal {
namespace json {
namespace {

Status CheckFinite(const Json& v, const std::string& path) {
  if (v.is_number_float() && !std::isfinite(v.get<double>()))
    return Status::InvalidInput("refusing to write a non-finite number at " +
                                (path.empty() ? std::string("the top") : path));
  if (v.is_object()) {
    for (const auto& [key, child] : v.items())
      BEAMCAL_RETURN_IF_ERROR(CheckFinite(child, path.empty() ? key : path + "." + key));
  } else if (v.is_array()) {
    for (size_t i = 0; i < v.size(); ++i)
      BEAMCAL_RETURN_IF_ERROR(CheckFinite(v[i], path + "[" + std::to_string(i) + "]"));
  }
  return Status::Ok();
}

}  // namespace

Json Vec(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

Json PoseJson(const Pose& pose) {
  const Eigen::Quaterniond& q = pose.rotation;
  return Json{{"p", Vec(pose.translation)}, {"q_wxyz", Json::array({q.w(), q.x(), q.y(), q.z()})}};
}

Json AxesJson(const SensorAxes& a) {
  return Json{{"x", a.x}, {"y", a.y}, {"z", a.z}, {"theta_deg", a.theta_deg}};
}

Json Optional(const std::optional<double>& v) { return v ? Json(*v) : Json(nullptr); }

StatusOr<std::string> DumpFinite(const Json& doc) {
  BEAMCAL_RETURN_IF_ERROR(CheckFinite(doc, ""));
  return doc.dump(1) + "\n";
}

}  // namespace json
}  // namespace beamcal
